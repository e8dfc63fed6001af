"""``serial://DEVICE:BAUD``: a serial port (telemetry radio, USB autopilot) as a link.

pyserial opens and configures the port (baud, 8N1, raw); the file descriptor is then watched
by the event loop, so a serial link costs no thread and the bytes go through the same frame
reassembly as TCP (one MAVLink frame per ``on_datagram`` call). Writes never block the loop:
what the port cannot take now is dropped and counted, like a lost datagram, because a stale
setpoint queued behind others is worse than a missing one.
"""
from __future__ import annotations

import asyncio
import os

from dgf_mav.errors import LinkError
from dgf_mav.link.transport import Channel, FrameReassembler, OnDatagram
from dgf_mav.link.urls import Endpoint

__all__ = ["SerialChannel", "SerialTransport"]


class SerialChannel:
    def __init__(self, endpoint: Endpoint, port, loop: asyncio.AbstractEventLoop, on_datagram: OnDatagram) -> None:
        self.endpoint = endpoint
        self.port = port
        self.fd = port.fileno()
        self.loop = loop
        self.assembler = FrameReassembler(on_datagram)
        self.sent = 0
        self.unsent = 0
        self.errors = 0
        self.received = 0
        self.closed = False
        loop.add_reader(self.fd, self._readable)

    @property
    def peer_known(self) -> bool:
        return not self.closed

    def confirm_sender(self) -> None:
        """A serial line has exactly one peer."""

    def _readable(self) -> None:
        try:
            data = os.read(self.fd, 65536)
        except BlockingIOError:
            return
        except OSError:
            self.errors += 1  # the device went away (USB unplugged): stop watching it
            self._stop_reading()
            return
        if not data:
            self._stop_reading()
            return
        self.received += len(data)
        self.assembler.feed(data)

    def _stop_reading(self) -> None:
        if not self.closed:
            self.loop.remove_reader(self.fd)

    def send(self, data: bytes) -> None:
        if self.closed:
            self.unsent += 1
            return
        try:
            written = os.write(self.fd, data)
        except BlockingIOError:
            self.unsent += 1
            return
        except OSError:
            self.errors += 1
            return
        if written < len(data):
            self.unsent += 1  # a torn frame: the receiver's parser skips it
        else:
            self.sent += 1

    def close(self) -> None:
        if self.closed:
            return
        self._stop_reading()
        self.closed = True
        try:
            self.port.close()
        except OSError:
            pass


class SerialTransport:
    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        try:
            import serial
        except ImportError:
            raise LinkError(f"{endpoint}: serial links need pyserial (pip install pyserial)") from None
        try:
            port = serial.Serial(endpoint.host, endpoint.port, timeout=0, write_timeout=0, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as err:
            reason = getattr(err, "strerror", None) or str(err)
            raise LinkError(f"{endpoint}: cannot open serial port: {reason}") from None
        os.set_blocking(port.fileno(), False)
        return SerialChannel(endpoint, port, asyncio.get_running_loop(), on_datagram)
