"""Faults injected into each task of a flight end it safely: the vehicles held, an
``internal_error`` (or ``stall``) in the record, ``error`` in metrics.json, the right exit code,
and ``run()`` returning or raising within a bounded wait — never a hang.

The mock flies in its own process (see harness); the seconds from fault to the end of ``run()``
are printed (``-s``) for the README's fault table, not asserted.
"""
from __future__ import annotations

import asyncio
import socket
import time

import pytest

from dgf_mav.errors import InternalError, LinkError
from dgf_mav.flight import readiness
from dgf_mav.flight.embedded import EmbeddedSwarm
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.flight.status import StatusView
from dgf_mav.link.dialects import Mode
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import make_controller

from .harness import MISSION, fly, metrics, read_events, until

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


def report(name: str, took: float, error: BaseException | None, result: dict | None,
           flight: Flight | None = None) -> None:
    code = error.exit_code if hasattr(error, "exit_code") else (0 if result and result.get("success") else 1)
    held = (f", {flight.held_at - flight.fault_at:.2f} s to every vehicle saying Hold on the GCS link"
            if flight is not None and getattr(flight, "held_at", None) and flight.fault_at else "")
    print(f"\nFAULT {name}: exit {code}, {took:.2f} s from fault to the end of run(){held}: {error or 'returned'}")


def assert_internal(flight: Flight, error: BaseException | None, task: str) -> dict:
    assert isinstance(error, InternalError) and error.exit_code == 4, error
    assert task in str(error)
    out = flight.out_dir
    m = metrics(out)
    assert m["error"] and task in m["error"] and m["internal_error"]["task"].startswith(task)
    assert m["success"] is False and m["aborted"] == "internal_error"
    kinds = [e["kind"] for e in read_events(out)]
    assert "internal_error" in kinds and "abort" in kinds
    return m


def assert_held(flight: Flight) -> None:
    """Every vehicle we armed was told Hold, and says so in its heartbeats on the mock's own
    ground-station link (read with pymavlink, independent of our sessions)."""
    kinds = [e["kind"] for e in read_events(flight.out_dir)]
    assert "hold" in kinds and "hold_failed" not in kinds
    modes = flight.gcs_modes
    assert modes and all(m == Mode.HOLD for m in modes.values()), modes


class RaisingController:
    """The mission's DGF, raising from game time ``at`` on: the bug that once hung ``run()``."""

    def __init__(self, mission, n: int, at: float = 3.0) -> None:
        self.inner = make_controller(mission, n=n)
        self.at = at
        self.flight: Flight | None = None

    @property
    def hole_names(self) -> list[str]:
        return self.inner.hole_names

    def step(self, q, p, t, active=None):
        if t >= self.at:
            if self.flight is not None and self.flight.fault_at is None:
                self.flight.fault_at = time.monotonic()
            raise ZeroDivisionError("injected: DGF step failed")
        return self.inner.step(q, p, t, active)


async def test_controller_raising_mid_flight_stops_safely_with_exit_4(tmp_path) -> None:
    ctrl = RaisingController(load_mission(MISSION), 3)
    flight, rec, error, result, took = await fly(
        tmp_path, controller=ctrl, setup=lambda f, r: setattr(ctrl, "flight", f))
    report("controller raises", took, error, result, flight)
    m = assert_internal(flight, error, "control-loop")
    assert "ZeroDivisionError" in m["error"]
    assert_held(flight)


@pytest.mark.parametrize("task,fault", [("gcs-heartbeat", "raise"), ("timesync", "hang")])
async def test_periodic_task_raising_or_hanging_stops_the_flight(tmp_path, task, fault) -> None:
    def setup(f: Flight, r) -> None:
        async def injected(beat=lambda: None):
            t_end = time.monotonic() + 6.0
            while time.monotonic() < t_end:
                beat()
                await asyncio.sleep(0.2)
            f.fault_at = time.monotonic()
            if fault == "raise":
                raise OSError("injected: send failed")
            await asyncio.Event().wait()  # hung: never beats again
        setattr(f.fleet, "heartbeats" if task == "gcs-heartbeat" else "timesync", injected)

    flight, rec, error, result, took = await fly(tmp_path, setup=setup)
    report(f"{task} {fault}", took, error, result, flight)
    m = assert_internal(flight, error, task)
    assert ("TaskHung" if fault == "hang" else "OSError") in m["error"]


async def test_configure_raising_during_readiness_ends_before_arming(tmp_path, monkeypatch) -> None:
    async def broken(s):
        raise KeyError("injected: configure failed")
    monkeypatch.setattr(readiness, "configure", broken)
    flight, rec, error, result, took = await fly(tmp_path)
    m = assert_internal(flight, error, "configure")
    assert not flight.roster.in_flight.any() and m["phase_reached"] in ("ready", "connect")


async def test_status_line_raising_stops_the_flight(tmp_path) -> None:
    class BrokenStatus(StatusView):
        flight: Flight | None = None

        def update(self, status) -> None:
            if status.get("phase") == "dgf" and self.flight is not None:
                self.flight.fault_at = self.flight.fault_at or time.monotonic()
                raise ValueError("injected: terminal gone")

    status = BrokenStatus(quiet=True)

    def setup(f: Flight, r) -> None:
        f.status = f.events.status = status
        status.flight = f
    flight, rec, error, result, took = await fly(tmp_path, setup=setup)
    report("status line raises", took, error, result, flight)
    assert_internal(flight, error, "control-loop")
    assert_held(flight)


async def test_record_write_failing_stops_the_flight_and_metrics_still_written(tmp_path) -> None:
    async def during(f: Flight, r, swarm) -> None:
        await until(lambda: f.mission_t > 2.0, 60, "game time 2 s")

        def broken(*a, **k):
            raise OSError(28, "injected: No space left on device")
        f.fault_at = time.monotonic()
        f.record.append = broken
    flight, rec, error, result, took = await fly(tmp_path, during=during)
    report("record write fails", took, error, result, flight)
    assert_internal(flight, error, "control-loop")
    assert_held(flight)


async def test_tlog_on_a_full_disk_is_an_internal_error(tmp_path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "flight.tlog").symlink_to("/dev/full")
    flight, rec, error, result, took = await fly(tmp_path)
    assert_internal(flight, error, "tlog")


async def test_unwritable_metrics_json_is_an_error_the_user_sees(tmp_path) -> None:
    out = tmp_path / "run"
    (out / "metrics.json").mkdir(parents=True)
    (out / "metrics.json" / "keep").write_text("x")

    async def during(f: Flight, r, swarm) -> None:
        await until(lambda: f.mission_t > 1.0, 60, "game time 1 s")
        f.abort("test")
    flight, rec, error, result, took = await fly(tmp_path, during=during)
    assert isinstance(error, InternalError) and "record" in str(error)
    assert flight.result["error"] and "record" in flight.result["error"]


async def test_attached_task_raising_stops_the_flight(tmp_path) -> None:
    def setup(f: Flight, r) -> None:
        async def pump():
            await until(lambda: f.phase == "dgf" and f.mission_t > 1.0, 120, "dgf")
            f.fault_at = time.monotonic()
            raise RuntimeError("injected: MQTT command pump crashed")
        f.attach("mqtt-commands", pump())
    flight, rec, error, result, took = await fly(tmp_path, setup=setup)
    report("mqtt pump raises", took, error, result, flight)
    assert_internal(flight, error, "mqtt-commands")
    assert_held(flight)


async def test_observer_errors_are_counted_and_reported_not_fatal(tmp_path) -> None:
    def boom() -> None:
        raise ValueError("injected: dashboard bug")

    async def during(f: Flight, r, swarm) -> None:
        r.fault = boom
        await until(lambda: f.events.observer_errors >= 5, 60, "observer errors")
        r.fault = None
        f.abort("test done")
    flight, rec, error, result, took = await fly(tmp_path, during=during)
    assert error is None, error
    assert result["observer_errors"] >= 5 and "dashboard bug" in result["last_observer_error"]
    assert result["error"] is None and result["aborted"] == "test done"


async def test_slow_handler_blocking_the_loop_is_a_stall_and_no_setpoint_follows(tmp_path) -> None:
    """An observer that blocks the event loop for 2 s: the vehicles' offboard-loss failsafe
    takes over; afterwards the flight records the stall, sends no setpoint, and holds."""
    sent_after: list[int] = []

    async def during(f: Flight, r, swarm) -> None:
        await until(lambda: f.mission_t > 2.0, 60, "game time 2 s")

        def block() -> None:
            r.fault = None
            f.fault_at = time.monotonic()
            time.sleep(2.0)
        r.fault = block
        await until(lambda: f.stall.stalled, 30, "the stall")
        sent_after.append(int(f.roster.streaming.any()))
    flight, rec, error, result, took = await fly(tmp_path, during=during)
    report("observer blocks the loop 2 s", took, error, result, flight)
    assert error is None, error
    assert result["aborted"] == "stall" and result["success"] is False and result["loop"]["stalls"] == 1
    kinds = [e["kind"] for e in read_events(flight.out_dir)]
    assert kinds.index("stall") < kinds.index("hold")
    assert sent_after == [0]  # nobody is streamed to after the stall
    stall = next(e for e in read_events(flight.out_dir) if e["kind"] == "stall")
    assert stall["gap_s"] > stall["limit_s"] == result["backstops"]["stall_limit_s"] == 1.0  # the mock's COM_OF_LOSS_T
    # the vehicles' failsafe had them, then the safe stop: nobody was pulled back into OFFBOARD
    assert flight.gcs_modes and all(m not in (Mode.OFFBOARD, None) for m in flight.gcs_modes.values()), \
        flight.gcs_modes


async def test_mock_child_failing_ends_the_run_at_once_with_its_message(tmp_path) -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    try:
        mission = load_mission(MISSION)
        async with EmbeddedSwarm(MISSION, 2, extra_args=("--local-port-base", str(port))) as swarm:
            flight = Flight(mission, swarm.endpoints, options=FlightOptions(ready_timeout_s=60.0),
                            out_dir=tmp_path / "run")
            flight.attach("mock-watch", swarm.watch(lambda message: flight.fail(LinkError(message))))
            started = time.monotonic()
            with pytest.raises(LinkError) as info:
                await asyncio.wait_for(flight.run(), 60)
            took = time.monotonic() - started
    finally:
        busy.close()
    print(f"\nFAULT mock child port in use: exit 3 after {took:.2f} s: {info.value}")
    assert info.value.exit_code == 3
    assert "in use" in str(info.value)
    assert metrics(tmp_path / "run")["error"]
