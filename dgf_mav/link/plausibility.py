"""Telemetry we refuse to believe: absurd values and vehicle clocks that jump.

Why here and not in the core: the core trusts its inputs (it is pure arithmetic), and a NaN
or a 1e9 m position from one forged or corrupted datagram would spread through the flocking
forces to every neighbour's setpoint in one cycle. The session checks each sample before it
reaches the :class:`~dgf_mav.link.telemetry.TelemetryTable`; rejected samples are counted by
reason and the counters end up in ``metrics.json`` (``link.rejected``).

Vehicle time (``time_boot_ms``) orders samples, so one datagram with a far-future stamp would
make every genuine sample after it look old and be discarded, and one with a stamp near zero
would look like a reboot and re-baseline the clock. A discontinuity is therefore only
believed once the samples on the new timeline have streamed like a clock for a while (each
one ahead of the last by about the time between them, for ``confirm_span_s``) *and* the old
timeline has gone quiet (:class:`VehicleClock`): a real reboot silences the old clock for the
boot time (PX4: ~0.6 s to the first LOCAL_POSITION_NED) and then streams the new one steadily.
Forged samples interleaved with a live stream never qualify, and random forged stamps do not
line up into a steady clock even while a loaded host delays the genuine stream: with the
looser rule (three samples in order, any spacing) a fuzzer's near-zero stamps, arriving
while a 3x in-process flight was 0.13 s late on one vehicle, passed for a reboot and put
that vehicle behind the wall in the record.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

MAX_POSITION_M = 100_000.0  # |local position| beyond 100 km is not a multicopter mission
MAX_SPEED_MS = 100.0  # |velocity| above 100 m/s is not a multicopter


def kinematics_problem(pos: tuple[float, float, float], vel: tuple[float, float, float]) -> str | None:
    """Reason to reject a LOCAL_POSITION_NED-like sample, or ``None`` if it is plausible."""
    values = (*pos, *vel)
    if not all(math.isfinite(v) for v in values):
        return "non_finite"
    if math.sqrt(pos[0] ** 2 + pos[1] ** 2 + pos[2] ** 2) > MAX_POSITION_M:
        return "position_range"
    if math.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2) > MAX_SPEED_MS:
        return "velocity_range"
    return None


def offset_problem(offset: tuple[float, float, float] | list[float]) -> str | None:
    """A vehicle EKF origin more than 100 km from the mission origin is refused."""
    if not all(math.isfinite(float(v)) for v in offset):
        return "origin_non_finite"
    if math.sqrt(sum(float(v) ** 2 for v in offset)) > MAX_POSITION_M:
        return "origin_range"
    return None


@dataclass
class _Candidate:
    vehicle_t: float
    arrival_t: float
    count: int
    first_arrival_t: float


class VehicleClock:
    """Accepts vehicle timestamps that move forward with ours; confirms discontinuities.

    ``check(vehicle_t, now)`` returns ``"ok"`` (newer sample on the current timeline),
    ``"old"`` (reordered or duplicated: keep the newer one we have), ``"reboot"`` (the clock
    restarted and enough samples confirm it: accept and re-baseline), or ``"jump"`` (not
    believed, yet). ``slack_s`` is how far vehicle time may run ahead of our elapsed time
    (clock drift, delay jitter, a burst after a gap).
    """

    def __init__(self, *, slack_s: float = 5.0, confirm: int = 3, confirm_window_s: float = 2.0,
                 quiet_s: float = 0.4, confirm_span_s: float = 0.3, step_slack_s: float = 0.25) -> None:
        self.slack_s = slack_s
        self.quiet_s = quiet_s
        self.confirm = confirm
        self.confirm_window_s = confirm_window_s
        self.confirm_span_s = confirm_span_s
        self.step_slack_s = step_slack_s
        self.last_vehicle_t = -math.inf
        self.last_arrival_t = -math.inf
        self._candidate: _Candidate | None = None

    def check(self, vehicle_t: float, now: float) -> str:
        if self.last_vehicle_t == -math.inf:
            self._accept(vehicle_t, now)
            return "ok"
        elapsed = max(0.0, now - self.last_arrival_t)
        ahead = vehicle_t - self.last_vehicle_t
        if 0.0 < ahead <= elapsed + self.slack_s:
            self._accept(vehicle_t, now)
            return "ok"
        if -1.0 <= ahead <= 0.0:
            return "old"
        return self._discontinuity(vehicle_t, now)

    def _discontinuity(self, vehicle_t: float, now: float) -> str:
        c = self._candidate
        if c is not None and 0.0 < vehicle_t - c.vehicle_t <= (now - c.arrival_t) + self.step_slack_s \
                and now - c.arrival_t <= self.confirm_window_s:
            c.count += 1
            c.vehicle_t, c.arrival_t = vehicle_t, now
        else:
            c = self._candidate = _Candidate(vehicle_t, now, 1, now)
        if c.count >= self.confirm and now - c.first_arrival_t >= self.confirm_span_s \
                and now - self.last_arrival_t >= self.quiet_s:
            self._candidate = None
            backwards = vehicle_t < self.last_vehicle_t
            self._accept(vehicle_t, now)
            return "reboot" if backwards else "resync"
        return "jump"

    def _accept(self, vehicle_t: float, now: float) -> None:
        self.last_vehicle_t = vehicle_t
        self.last_arrival_t = now
