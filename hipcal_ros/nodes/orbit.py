"""orbit: apogee and perigee passages with apogee-to-apogee orbit numbers, from the ephemeris,
on ``/hipcal/orbit/events`` — the one source of orbit boundaries for the other nodes.

The worked example of a calibration node: the computation is a ROS-free stage
(``hipcal_ros.estimators.orbit_events.OrbitStage``: config dataclass, inputs, outputs,
``on_block``/``on_end``) and this shell only names it. Params file: ``config/orbit.yaml``.
"""
from __future__ import annotations

from ..estimators.orbit_events import OrbitStage
from .calibration import StageNode


class OrbitNode(StageNode):
    """Apogee/perigee events and orbit numbers from the ephemeris."""

    stage_class = OrbitStage
