"""orbit: apogee and perigee passages with apogee-to-apogee orbit numbers, from the ephemeris,
on ``/hipcal/orbit/events`` — the one source of orbit boundaries for the other nodes.

The worked example of a calibration node: parameters in ``declare_params``, one input with
credits, the accumulator (``hipcal_ros.estimators.orbit_events``, no ROS) fed with typed
blocks, one flow-controlled solution topic, ``on_inputs_ended`` for the end of stream.
Params file: ``config/orbit.yaml``. Eclipses and eq. 8.1 follow with the orbit node's issue.
"""
from __future__ import annotations

from hipcal_msgs.msg import EphemerisBlock, OrbitEvent

from ..blocks import EphemerisBlock as Ephemeris
from ..blocks import OrbitEvent as OrbitEventBlock
from ..blocks import stamp_ns
from ..estimators.orbit_events import ApsisAccumulator
from .calibration import CalibrationNode

EPHEMERIS = "/hipparcos/orbit/ephemeris"
EVENTS = "/hipcal/orbit/events"


class OrbitNode(CalibrationNode):
    """Apogee/perigee events and orbit numbers from the ephemeris."""

    default_name = "orbit"
    flow_inputs = (EPHEMERIS,)
    flow_outputs = (EVENTS,)

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        self.apsides = ApsisAccumulator(first_orbit=self.first_orbit)
        self.events = self.add_output(OrbitEvent, EVENTS)
        self.add_input(EphemerisBlock, EPHEMERIS, self.on_ephemeris)

    def declare_params(self) -> None:
        self.first_orbit = self.param("first_orbit", 1, "Orbit number of the first apogee "
                                      "seen (events before it get this number minus one)",
                                      min_value=1, max_value=2**32 - 1)
        self.declare_flow_params()

    def on_ephemeris(self, block: Ephemeris) -> None:
        events, refused = self.apsides.add(block)
        if refused:
            self.reject("ephemeris_not_increasing", f"{refused} sample(s) not after the last "
                        "one taken (out of order or repeated)", refused)
        for e in events:
            self.emit(self.events, OrbitEventBlock(
                stamp_utc_ns=stamp_ns(e.utc_s), orbit=e.orbit, kind=e.kind, utc_s=e.utc_s,
                obt_ticks=0, altitude_m=e.altitude_m, eclipse_duration_s=0.0))

    def diagnostic_values(self):
        return {"orbit": self.apsides.orbit}
