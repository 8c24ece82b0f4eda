"""clock: on-board-time drift of section 8.2 — one ClockSolution per orbit (and its revisions)
on ``/hipcal/clock/solution``, the delays it bridges on ``/hipcal/clock/station_delays``, the
time tagging's ``/hipcal/time/tagged`` re-published with them on ``/hipcal/time/corrected``,
and the service ``~/obt_to_utc`` (hipcal_msgs/srv/ObtToUtc) answering from the solutions this
node has published (``hipcal_ros.clock_model``).

The computation is the ROS-free ``hipcal_ros.estimators.clock.ClockStage``; this shell names
it and serves conversions. Params file: ``config/clock.yaml``.
"""
from __future__ import annotations

import array

import numpy as np

from ..blocks import ClockSolution
from ..clock_model import ClockModel, ClockModelError
from ..estimators.clock import ClockStage
from .calibration import StageNode

#: solutions kept for the service (about a year of orbits)
KEEP_ORBITS = 1000


class ClockNode(StageNode):
    """Tagged time -> per-orbit clock solutions and corrected time; OBT -> UTC on request."""

    stage_class = ClockStage

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from hipcal_msgs.srv import ObtToUtc
        self.published: dict[int, ClockSolution] = {}
        self._model: ClockModel | None = None
        self.create_service(ObtToUtc, "~/obt_to_utc", self._srv_obt_to_utc)

    def _emit(self, emitted) -> None:
        super()._emit(emitted)
        for _topic, block in emitted:
            if isinstance(block, ClockSolution):
                self.published[block.orbit] = block
                self._model = None
        while len(self.published) > KEEP_ORBITS:
            del self.published[min(self.published)]

    def _srv_obt_to_utc(self, request, response):
        ticks = np.frombuffer(request.obt_ticks, np.uint64) if len(request.obt_ticks) else \
            np.zeros(0, np.uint64)
        if self._model is None:
            self._model = ClockModel(self.published.values())
        model = self._model
        orbit = int(request.orbit) if request.use_orbit else None
        try:
            utc, sigma, leap = model.utc_leap_s(ticks, orbit)
            tt, _ = model.tt_s(ticks, orbit)
            which = model.which(ticks, orbit)
        except ClockModelError as exc:
            self.reject("service_error.obt_to_utc", str(exc))
            utc = tt = sigma = np.full(ticks.shape, np.nan)
            leap = np.zeros(ticks.shape, dtype=bool)
            which = np.full(ticks.shape, -1)
        orbits = np.array([model.solutions[i].orbit if i >= 0 else 0 for i in which.tolist()],
                          np.uint32)
        response.utc_s = array.array("d", utc.astype(float).tobytes())
        response.tt_s = array.array("d", tt.astype(float).tobytes())
        response.sigma_s = array.array("d", sigma.astype(float).tobytes())
        response.covered = [bool(i >= 0) for i in which.tolist()]
        response.in_leap_second = [bool(x) for x in leap.tolist()]
        response.orbit = array.array("I", orbits.tobytes())
        response.n_solutions = len(model)
        self.counters["served.obt_to_utc"] += 1
        return response
