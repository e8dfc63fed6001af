"""Link loss from real MAVLink 2 frames: sequence gaps are lost frames, per vehicle and sender."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.view.health import LinkMeter, frame_source


def frames(sysid: int, seqs: list[int]) -> list[bytes]:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    out = []
    for seq in seqs:
        mav.seq = seq
        out.append(mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav))
    return out


def test_sequence_gaps_count_as_lost_frames_per_vehicle_and_wrap_at_256() -> None:
    meter = LinkMeter(2)
    sent = list(range(240, 256)) + list(range(0, 40))  # wraps past 255
    kept = [s for k, s in enumerate(sent) if k % 4 != 3]  # every fourth frame lost
    for data in frames(1, kept):
        meter.feed(0, data)
    meter.feed(1, b"".join(frames(2, list(range(10)))))  # several frames in one datagram, none lost
    assert meter.received == [len(kept), 10]
    assert meter.lost[0] == len(sent) - len(kept) - (1 if sent[-1] not in kept else 0)
    loss = meter.loss()
    assert abs(loss[0] - 0.25) < 0.03 and loss[1] == 0.0


def test_duplicates_and_junk_are_not_loss() -> None:
    meter = LinkMeter(1)
    a, b = frames(1, [5, 6])
    for data in (a, b, b, b"\x00junk\xfd", a):  # b repeated, then an old frame again
        meter.feed(0, data)
    assert meter.lost == [0]
    assert frame_source(a) == (5, 1, 1) and frame_source(b"\xfe\x09\x07\x03\x01\x00") == (7, 3, 1)
    assert LinkMeter(1).loss() == [None]  # nothing heard yet: unknown, not zero


def test_fan_out_serves_every_observer_and_still_reports_a_failing_one() -> None:
    import pytest

    from dgf_mav.cli.view import FanOut

    class Seen:
        def __init__(self, fail: bool = False) -> None:
            self.calls: list[tuple[str, dict]] = []
            self.fail = fail

        def on_state(self, snapshot: dict) -> None:
            self.calls.append(("state", snapshot))
            if self.fail:
                raise RuntimeError("broken dashboard")

        def on_event(self, event: dict) -> None:
            self.calls.append(("event", event))

    broken, fine = Seen(fail=True), Seen()
    assert FanOut.of(None, None) is None and FanOut.of(None, fine) is fine
    fan = FanOut.of(broken, None, fine)
    with pytest.raises(RuntimeError, match="broken dashboard"):  # the flight counts it (observer_errors)
        fan.on_state({"t": 1.0})
    fan.on_event({"kind": "start"})
    assert fine.calls == [("state", {"t": 1.0}), ("event", {"kind": "start"})]
    assert broken.calls == fine.calls
