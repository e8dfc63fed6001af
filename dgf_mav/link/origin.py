"""Placing a vehicle's own EKF frame in the mission frame, from whichever message says it best.

Why ranked sources: PX4 does not stream GPS_GLOBAL_ORIGIN on the offboard link, HOME_POSITION
is where the vehicle armed (not always its EKF origin), and a GLOBAL_POSITION_INT paired with a
LOCAL_POSITION_NED of the same instant works everywhere but carries the GPS noise. The best
source seen wins; once armed the origin is frozen and a moving one is rejected and counted.
"""
from __future__ import annotations

import numpy as np

from dgf_mav.link.frames import origin_from_gps_global_origin, reference_from_global, reference_from_home
from dgf_mav.link.plausibility import offset_problem

__all__ = ["OriginTracking"]


class OriginTracking:
    """Mixed into :class:`~dgf_mav.link.session.VehicleSession`, whose state it uses (``frame``,
    ``table``, ``index``, ``origin_source``, ``origin_frozen``, ``_global_refs``, ``_local_refs``)."""

    def _on_global_position(self, msg, now: float) -> None:
        if self.origin_source is None:
            self._global_refs.append((msg.time_boot_ms, reference_from_global(msg)))
            self._try_global_pairing()

    def _try_global_pairing(self) -> None:
        for gt, geo in self._global_refs:
            for lt, local in self._local_refs:
                if abs(gt - lt) <= 5:
                    self._set_offset(self.frame.offset_from_reference(geo, local), "global_position")
                    return

    def _on_gps_origin(self, msg, now: float) -> None:
        self._set_offset(self.frame.offset_from_origin(origin_from_gps_global_origin(msg)), "gps_global_origin")

    def _on_home(self, msg, now: float) -> None:
        if self.origin_source in (None, "global_position"):
            geo, local = reference_from_home(msg)
            self._set_offset(self.frame.offset_from_reference(geo, local), "home_position")

    def _set_offset(self, offset: np.ndarray, source: str) -> None:
        rank = {"global_position": 0, "home_position": 1, "gps_global_origin": 2}
        if self.origin_source is not None and rank[source] < rank[self.origin_source]:
            return
        problem = offset_problem(offset)
        if problem is not None:
            self._reject(problem)
            return
        if self.origin_frozen and self.table.offset_known[self.index]:
            if np.linalg.norm(self.table.offset[self.index] - offset) > 0.5:
                self._reject("origin_moved_in_flight")
            return
        moved = self.table.offset_known[self.index] and np.linalg.norm(self.table.offset[self.index] - offset) > 0.5
        self.table.offset[self.index] = offset
        self.table.offset_known[self.index] = True
        if self.origin_source != source or moved:
            self.on_event("origin", {"uav": self.index, "source": source,
                                     "offset": [round(float(x), 3) for x in offset]})
        self.origin_source = source
