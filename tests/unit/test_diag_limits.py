"""Diagnostics thresholds without ROS: Limit checks on a stage's status, the generic
rejected-fraction and staleness checks, and the stages' own limits from their configs."""
import dataclasses

import pytest

from hipcal_ros.estimators.base import ERROR, WARN, Limit, check_limits, flow_findings
from hipcal_ros.estimators.orbit_events import OrbitConfig, OrbitStage
from hipcal_ros.estimators.time_tagging import TimeTagConfig, TimeTagStage


@dataclasses.dataclass
class Cfg:
    diag_max_x: float = 2.0
    diag_min_x: float = -1.0


def test_limits_give_level_and_reason_naming_value_limit_and_parameter():
    limits = (Limit("x", "residual rms", below="diag_min_x", above="diag_max_x", unit="ms",
                    scale=1e3),
              Limit("y", "drift", above="diag_max_x", level=ERROR))
    assert check_limits(limits, Cfg(), {"x": 1.0}) == []
    assert check_limits(limits, Cfg(), {}) == []          # not known yet: not checked
    found = check_limits(limits, Cfg(), {"x": 2.5, "y": 3.0})
    assert [lvl for lvl, _ in found] == [ERROR, WARN]     # worst first
    assert found[1][1] == "residual rms 2500 ms above 2000 ms (diag_max_x)"
    assert check_limits(limits, Cfg(), {"x": -2.0})[0][1].startswith("residual rms -2000 ms below")
    assert check_limits(limits, Cfg(), {"x": float("nan")})[0][0] == WARN


def test_generic_checks_rejected_fraction_and_data_staleness():
    assert flow_findings(100, 0, 1000.0, 900.0, 0.1, 86400.0) == []
    [(level, reason)] = flow_findings(80, 20, None, None, 0.1, 86400.0)
    assert level == ERROR and "20 of 100 input messages rejected (20.0 % > 10.0 %" in reason
    [(level, reason)] = flow_findings(10, 0, 100000.0, 0.0, 0.1, 86400.0)
    assert level == WARN and "no solution for 27.78 h of data time" in reason
    assert flow_findings(10, 0, 100000.0, 0.0, 0.1, 0.0) == []   # 0: off


def test_orbit_stage_warns_on_a_period_out_of_range():
    stage = OrbitStage(OrbitConfig(diag_max_period_s=30000.0))
    assert stage.check() == []                  # no orbit closed yet
    stage.events.last_period_s = 38327.0
    [(level, reason)] = stage.check()
    assert level == WARN and reason == ("orbital period 3.833e+04 s above 3e+04 s "
                                        "(diag_max_period_s)")
    nominal = OrbitStage(OrbitConfig())
    nominal.events.last_period_s = 38327.0
    assert nominal.check() == []


@pytest.mark.parametrize("sigma, expect", [(40e-6, 0), (0.9e-3, 1)])
def test_timetag_stage_checks_the_handover_sigma(sigma, expect):
    stage = TimeTagStage(TimeTagConfig())
    stage.last_handover_sigma_s = sigma
    stage.handovers_solved = 3
    found = stage.check()
    assert len(found) == expect
    if expect:
        assert "formal error of the last relative delay 0.9 ms above 0.5 ms" in found[0][1]


def test_the_clock_warns_when_its_spline_fits_worse_than_the_params_file_allows():
    from hipcal_ros.estimators.base import config_from
    from hipcal_ros.estimators.clock import ClockConfig, ClockStage
    stage = ClockStage(config_from(ClockConfig, {"diag_max_rms_residual_s": 3e-4}))
    assert stage.check() == []                         # nothing solved yet: nothing checked
    stage.last = {"rms_spline_s": 2e-4}                # as _solve leaves it after an orbit
    assert stage.check() == []
    stage.last = {"rms_spline_s": 4.5e-4}
    [(level, reason)] = stage.check()
    assert level == WARN and "residual rms of the last orbit's spline 450 us above 300 us" in reason
