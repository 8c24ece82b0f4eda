"""timetag: ground-station time tagging of section 8.2 — emission UTC/TT, light time, lock-in
errors and station delay corrections of every telemetry format on ``/hipcal/time/tagged``,
relative station delays at hand-overs on ``/hipcal/time/station_delays`` (the clock node
re-publishes the tagged stream with its bridged delays on ``/hipcal/time/corrected``).

The computation is the ROS-free ``hipcal_ros.estimators.time_tagging.TimeTagStage``; this
shell only names it. Params file: ``config/timetag.yaml``.
"""
from __future__ import annotations

from ..estimators.time_tagging import TimeTagStage
from .calibration import StageNode


class TimeTagNode(StageNode):
    """Time tags -> corrected emission times and station delays."""

    stage_class = TimeTagStage
