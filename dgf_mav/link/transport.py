"""Transports move bytes and nothing else: one method, ``open``, like httpx's transport.

Why a callback rather than ``async recv()``: at 100+ vehicles the controller takes ~10 000
datagrams a second, and a queue plus a task switch per datagram costs more than decoding it.
The transport calls ``on_datagram(bytes)`` from the event loop as bytes arrive; the session
decodes in place. Tests swap in :class:`MockTransport` (an in-memory peer) or wrap any
transport in :class:`LossyTransport` to drop and delay datagrams without patching sockets.

Stream transports (TCP, serial) deliver one MAVLink frame per call, reassembled from the byte stream,
so sessions never see the difference between UDP and TCP.
"""
from __future__ import annotations

import asyncio
import random
import socket
from collections.abc import Callable
from typing import Protocol

from dgf_mav.errors import LinkError
from dgf_mav.link.codec import PROTOCOL_V1, PROTOCOL_V2, frame_at
from dgf_mav.link.urls import Endpoint

OnDatagram = Callable[[bytes], None]


class Channel(Protocol):
    """An open link to one vehicle. ``send`` never blocks: datagrams are fire-and-forget."""

    endpoint: Endpoint

    def send(self, data: bytes) -> None: ...

    def close(self) -> None: ...

    def confirm_sender(self) -> None:
        """The datagram being delivered came from the vehicle: answer its sender from now on."""

    @property
    def peer_known(self) -> bool: ...


class Transport(Protocol):
    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel: ...


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, channel: "UdpChannel") -> None:
        self.channel = channel

    def datagram_received(self, data: bytes, addr: tuple) -> None:  # type: ignore[override]
        ch = self.channel
        if ch.learn_peer and not ch.confirmed:
            # udpin, before the vehicle is identified: answer whoever sent last (PX4 SITL
            # sends from 14580+i). Afterwards only frames the session accepted as the
            # vehicle's (confirm_sender) may move the peer, so junk or a second system from
            # another address cannot hijack our setpoints; a restarted vehicle on a new
            # source port is still followed, since its own frames confirm the new address.
            ch.peer = addr
        ch.received += 1
        ch.current = addr
        try:
            ch.on_datagram(data)
        finally:
            ch.current = None

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable on udpout while the vehicle is not up yet: count, keep going.
        self.channel.errors += 1


class UdpChannel:
    def __init__(self, endpoint: Endpoint, on_datagram: OnDatagram, learn_peer: bool) -> None:
        self.endpoint = endpoint
        self.on_datagram = on_datagram
        self.learn_peer = learn_peer
        self.peer: tuple | None = None
        self.confirmed = False  # peer fixed by a frame the session accepted
        self.current: tuple | None = None  # sender of the datagram being delivered
        self.peer_moves = 0
        self.sock_transport: asyncio.DatagramTransport | None = None
        self.sent = 0
        self.received = 0
        self.unsent = 0
        self.errors = 0

    @property
    def peer_known(self) -> bool:
        return self.peer is not None

    def confirm_sender(self) -> None:
        addr = self.current
        if not self.learn_peer or addr is None or (self.confirmed and addr == self.peer):
            return
        if self.confirmed:
            self.peer_moves += 1
        self.peer = addr
        self.confirmed = True

    def send(self, data: bytes) -> None:
        self.send_to(data, self.peer)

    def send_to(self, data: bytes, addr: tuple | None) -> None:
        """Send to one address (a shared link answers each vehicle where its frames came from)."""
        tr = self.sock_transport
        if tr is None or addr is None or tr.is_closing():
            self.unsent += 1
            return
        try:
            tr.sendto(data, addr)
            self.sent += 1
        except OSError:
            self.errors += 1

    def close(self) -> None:
        if self.sock_transport is not None:
            self.sock_transport.close()


class UdpTransport:
    """Real UDP sockets: ``udpin`` binds and learns the peer, ``udpout`` sends first."""

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        loop = asyncio.get_running_loop()
        if endpoint.mode == "udpin":
            channel = UdpChannel(endpoint, on_datagram, learn_peer=True)
            family = socket.AF_INET6 if ":" in endpoint.host else socket.AF_INET
            try:
                tr, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(channel), local_addr=(endpoint.host, endpoint.port), family=family
                )
            except OSError as err:
                raise LinkError(f"{endpoint}: cannot listen: {err.strerror or err}") from None
        elif endpoint.mode == "udpout":
            channel = UdpChannel(endpoint, on_datagram, learn_peer=False)
            try:
                infos = await loop.getaddrinfo(endpoint.host, endpoint.port, type=socket.SOCK_DGRAM)
            except OSError as err:
                raise LinkError(f"{endpoint}: cannot resolve {endpoint.host!r}: {err.strerror or err}") from None
            family, _, _, _, addr = infos[0]
            try:
                tr, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(channel), local_addr=("0.0.0.0" if family == socket.AF_INET else "::", 0),
                    family=family,
                )
            except OSError as err:
                raise LinkError(f"{endpoint}: cannot open socket: {err.strerror or err}") from None
            channel.peer = addr
        else:
            raise LinkError(f"{endpoint}: UdpTransport cannot open {endpoint.mode}")
        _grow_buffers(tr.get_extra_info("socket"))
        channel.sock_transport = tr  # type: ignore[assignment]
        return channel


def _grow_buffers(sock: socket.socket | None) -> None:
    """Bursts of telemetry from many vehicles overflow the default 200 kB receive buffer."""
    if sock is None:
        return
    for opt in (socket.SO_RCVBUF, socket.SO_SNDBUF):
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, 1 << 20)
        except OSError:
            pass


class FrameReassembler:
    """Cuts a byte stream into MAVLink frames; junk between frames is skipped."""

    def __init__(self, on_frame: OnDatagram, max_buffer: int = 1 << 16) -> None:
        self.on_frame = on_frame
        self.buf = bytearray()
        self.max_buffer = max_buffer

    def feed(self, data: bytes) -> None:
        buf = self.buf
        buf += data
        i = 0
        n = len(buf)
        while i < n:
            magic = buf[i]
            if magic not in (PROTOCOL_V1, PROTOCOL_V2):
                i += 1
                continue
            found = frame_at(buf, i)
            if found is None:
                break  # incomplete frame: wait for more bytes
            length, _ = found
            self.on_frame(bytes(buf[i : i + length]))
            i += length
        del buf[:i]
        if len(buf) > self.max_buffer:
            buf.clear()


class TcpChannel:
    def __init__(self, endpoint: Endpoint, writer: asyncio.StreamWriter, reader_task: asyncio.Task) -> None:
        self.endpoint = endpoint
        self.writer = writer
        self.reader_task = reader_task
        self.sent = 0
        self.errors = 0

    @property
    def peer_known(self) -> bool:
        return not self.writer.is_closing()

    def confirm_sender(self) -> None:
        """A TCP connection has exactly one peer."""

    def send(self, data: bytes) -> None:
        if self.writer.is_closing():
            self.errors += 1
            return
        self.writer.write(data)
        self.sent += 1

    def close(self) -> None:
        self.reader_task.cancel()
        self.writer.close()


class TcpTransport:
    """TCP client (``tcp://HOST:PORT``, e.g. SITL's 5760 or mavlink-router's TCP server)."""

    def __init__(self, connect_timeout: float = 5.0) -> None:
        self.connect_timeout = connect_timeout

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(endpoint.host, endpoint.port), self.connect_timeout
            )
        except (OSError, asyncio.TimeoutError) as err:
            reason = getattr(err, "strerror", None) or str(err) or "timed out"
            raise LinkError(f"{endpoint}: cannot connect: {reason}") from None
        assembler = FrameReassembler(on_datagram)

        async def pump() -> None:
            while True:
                data = await reader.read(65536)
                if not data:
                    return
                assembler.feed(data)

        task = asyncio.get_running_loop().create_task(pump(), name=f"tcp-read {endpoint}")
        return TcpChannel(endpoint, writer, task)


class NetworkTransport:
    """The default: UDP for ``udpin``/``udpout``, TCP for ``tcp``, a serial port for ``serial``;
    endpoints of a shared link (several vehicles on one URL) open it once
    (:mod:`dgf_mav.link.shared`)."""

    def __init__(self) -> None:
        from dgf_mav.link.serial import SerialTransport
        from dgf_mav.link.shared import SharedTransport

        self.udp = UdpTransport()
        self.tcp = TcpTransport()
        self.serial = SerialTransport()
        self.shared = SharedTransport(_ByMode(self))

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        return await self.shared.open(endpoint, on_datagram)


class _ByMode:
    def __init__(self, net: NetworkTransport) -> None:
        self.net = net

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        net = self.net
        inner = net.tcp if endpoint.mode == "tcp" else net.serial if endpoint.mode == "serial" else net.udp
        return await inner.open(endpoint, on_datagram)  # type: ignore[attr-defined]


class MockChannel:
    def __init__(self, transport: "MockTransport", endpoint: Endpoint, on_datagram: OnDatagram) -> None:
        self.endpoint = endpoint
        self.transport = transport
        self.on_datagram = on_datagram
        self.closed = False
        self.sent: list[bytes] = []

    @property
    def peer_known(self) -> bool:
        return True

    def confirm_sender(self) -> None:
        """The in-memory peer is the only sender."""

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        self.sent.append(data)
        for reply in self.transport.handler(self.endpoint, data) or ():
            self.transport.deliver(self.endpoint, reply)

    def close(self) -> None:
        self.closed = True


class MockTransport:
    """In-memory peer: ``handler(endpoint, datagram)`` returns the datagrams to answer with.

    ``deliver`` pushes unsolicited datagrams (telemetry) to the session, on the next loop turn
    so that the order of events is that of a real socket.
    """

    def __init__(self, handler: Callable[[Endpoint, bytes], list[bytes] | None]) -> None:
        self.handler = handler
        self.channels: dict[Endpoint, MockChannel] = {}

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        channel = MockChannel(self, endpoint, on_datagram)
        self.channels[endpoint] = channel
        return channel

    def deliver(self, endpoint: Endpoint, data: bytes) -> None:
        channel = self.channels[endpoint]
        asyncio.get_running_loop().call_soon(lambda: None if channel.closed else channel.on_datagram(data))


class _LossyChannel:
    def __init__(self, inner: Channel, transport: "LossyTransport") -> None:
        self.inner = inner
        self.endpoint = inner.endpoint
        self.t = transport

    @property
    def peer_known(self) -> bool:
        return self.inner.peer_known

    def confirm_sender(self) -> None:
        self.inner.confirm_sender()  # only meaningful when delivery is not delayed

    def send(self, data: bytes) -> None:
        self.t.pass_through(self.inner.send, data)

    def close(self) -> None:
        self.inner.close()


class LossyTransport:
    """Wraps a transport, dropping a fraction of datagrams and delaying the rest, both ways."""

    def __init__(self, inner: Transport, *, loss: float = 0.0, delay_s: float = 0.0, seed: int = 0) -> None:
        self.inner = inner
        self.loss = loss
        self.delay_s = delay_s
        self.rng = random.Random(seed)
        self.dropped = 0

    def pass_through(self, fn: OnDatagram, data: bytes) -> None:
        if self.loss and self.rng.random() < self.loss:
            self.dropped += 1
            return
        if self.delay_s > 0:
            asyncio.get_running_loop().call_later(self.delay_s, fn, data)
        else:
            fn(data)

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        inner = await self.inner.open(endpoint, lambda data: self.pass_through(on_datagram, data))
        return _LossyChannel(inner, self)
