"""timetag: ground-station time tagging of section 8.2 — emission UTC/TT, light time, lock-in
errors and station delay corrections of every telemetry format on ``/hipcal/time/corrected``,
relative station delays at hand-overs on ``/hipcal/time/station_delays``.

The computation is the ROS-free ``hipcal_ros.estimators.time_tagging.TimeTagStage``; this
shell only names it. Params file: ``config/timetag.yaml``.
"""
from __future__ import annotations

from ..estimators.time_tagging import TimeTagStage
from .calibration import StageNode


class TimeTagNode(StageNode):
    """Time tags -> corrected emission times and station delays."""

    stage_class = TimeTagStage
