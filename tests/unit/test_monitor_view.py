"""The monitor's ROS-free parts: panels on real messages, the state (lag, ends, staleness),
the text snapshot, and the Foxglove layout's topics and fields."""
import dataclasses
import json
import pathlib

import pytest
from hipcal_msgs.msg import OrbitEvent, ReplayStatus, StationDelayCalibration

from hipcal_ros.bag.schema import msg_text
from hipcal_ros.monitor.model import STALE_AFTER_S, MonitorState
from hipcal_ros.monitor.registry import Row, panel, panels
from hipcal_ros.monitor.view import snapshot_text, sparkline
from hipcal_ros.topics import BY_NAME, RAW_TOPICS

LAYOUT = pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros/config/foxglove/hipcal.json"
T0 = 631_152_000.0


def apogee(orbit, utc_s, period_s):
    msg = OrbitEvent(orbit=orbit, kind="apogee", utc_s=utc_s, altitude_m=35.8e6,
                     period_s=period_s, eclipse_s=1200.0, exposure_factor=0.97)
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(utc_s), 0
    return msg


def test_the_built_in_panels_are_registered_for_their_topics():
    topics = set(panels())
    assert {"/hipcal/orbit/events", "/hipcal/time/tagged", "/hipcal/time/corrected",
            "/hipcal/time/station_delays",
            "/hipcal/clock/solution", "/hipcal/clock/station_delays"} <= topics
    assert topics <= set(BY_NAME)


def test_a_second_panel_for_a_topic_is_refused():
    panels()
    with pytest.raises(ValueError, match="already registered"):
        panel("/hipcal/orbit/events", title="x", node="x")(lambda m: [])


def test_orbit_rows_in_mission_units_series_and_lag_behind_replay():
    state = MonitorState(panels(), [t.name for t in RAW_TOPICS])
    topic = "/hipcal/orbit/events"
    for k in range(3):
        state.on_solution(topic, apogee(k + 1, T0 + 38000.0 * k, 38000.0 + k), wall_s=10.0 + k)
    status = ReplayStatus(state="playing", data_utc_s=T0 + 80000.0, fraction_done=0.5,
                          achieved_rate=1000.0, messages_published=5, messages_total=10)
    state.on_replay_status("/replay", status, wall_s=12.0)
    ts = state.topics[topic]
    rows = {r.key: r for r in ts.rows}
    assert ts.orbit == 3 and ts.received == 3
    assert rows["period"].unit == "h" and rows["period"].value == pytest.approx(38002.0 / 3600)
    assert rows["altitude"].value == pytest.approx(35800.0)
    assert list(ts.series["period"]) == pytest.approx([(38000.0 + k) / 3600 for k in range(3)])
    assert state.lag_s(topic) == pytest.approx(80000.0 - 76000.0)


def test_snapshot_shows_levels_reasons_and_staleness():
    state = MonitorState(panels(), [t.name for t in RAW_TOPICS])
    delay = StationDelayCalibration(reference_station="ODW", station="GDS", utc_s=T0,
                                    relative_delay_s=0.0123, sigma_s=45e-6, n_samples=400)
    state.on_solution("/hipcal/time/station_delays", delay, wall_s=1.0)
    state.on_diagnostics("/timetag", 1, "formal error of the last relative delay 0.9 ms "
                         "above 0.5 ms (diag_max_handover_sigma_s)", {}, wall_s=1.0)
    state.on_diagnostics("/orbit", 0, "ok", {}, wall_s=1.0)
    state.on_flow_end("/hipcal/time/station_delays", "/timetag", 7)
    state.on_raw("/hipparcos/tm/time_tags", 1000, T0 + 5.0, wall_s=1.0)
    state.on_flow_end("/hipparcos/tm/time_tags", "/replay", 3)
    text = snapshot_text(state, now_s=2.0, width=160)
    assert "yes (3; 2 not seen here)" in text
    assert "12.3000 ± 0.045 ms" in text and "45.0 µs" in text
    assert "GDS vs ODW" in text
    assert "/timetag WARN formal error of the last relative delay 0.9 ms" in text
    assert "received 1 of 7 published" in text
    assert "/orbit OK" in text
    assert "/clock - no publisher in the graph" in text
    later = snapshot_text(state, now_s=2.0 + STALE_AFTER_S, width=160)
    assert "/orbit STALE last /diagnostics" in later


def test_a_panel_that_fails_on_a_message_is_shown_not_raised():
    state = MonitorState(panels(), [])
    state.on_solution("/hipcal/orbit/events", object(), wall_s=1.0)
    assert "AttributeError" in state.topics["/hipcal/orbit/events"].error
    assert "panel error" in snapshot_text(state, 1.0)


def test_sparkline_and_row_text():
    assert sparkline([0, 1, 2, 3]) == "▁▃▆█"
    assert sparkline([5, 5]) == "▄▄"
    assert Row("rate", 1.5, "µs/s", sigma=0.25, fmt=".2f").value_text() == "1.50 ± 0.25 µs/s"
    assert Row("kind", "apogee").numeric is None


def test_foxglove_layout_plots_existing_topics_and_fields():
    doc = json.loads(LAYOUT.read_text())
    configs = doc["configById"]

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(configs)
    types = {**{t: v.type for t, v in BY_NAME.items()},
             "/replay/status": "hipcal_msgs/msg/ReplayStatus"}
    paths = [p["value"] for c in configs.values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in configs.values() if "topicPath" in c]
    assert len(paths) >= 15
    for path in paths:
        topic = path.split("{")[0].split(".")[0]
        field = path.split("}")[-1].split(".")[1].split("[")[0]
        assert topic in types, path
        fields = {line.split()[1] for line in msg_text(types[topic]).splitlines()
                  if line.strip() and not line.startswith("#") and "=" not in line.split("#")[0]}
        assert field in fields, (path, sorted(fields))
    # solutions are plotted at their data time (header stamp): in the live view, a bag
    # from `solve` (log time = data time) and one from `reprocess` (log time = receipt) alike
    assert all(p["timestampMethod"] == "headerStamp" for c in configs.values()
               for p in c.get("paths", []) if p["value"].startswith("/hipcal/"))
    plotted = {p.split("{")[0].split(".")[0] for p in paths}
    assert {"/hipcal/clock/solution", "/hipcal/time/station_delays", "/hipcal/time/corrected",
            "/hipcal/clock/station_delays", "/hipcal/orbit/events", "/replay/status"} <= plotted


def test_clock_panel_evaluates_the_solution_at_mid_orbit_with_its_formal_error():
    import numpy as np

    from hipcal_ros.clock_model import offset_s
    from hipcal_ros.convert import from_block, to_block
    from unit.test_clock_model import fitted, truth

    rng = np.random.default_rng(3)
    obt_s = 1e6 + np.arange(0, 36000, 10.6667)
    interior = np.linspace(obt_s[0], obt_s[-1], 12)[1:-1]
    solution = fitted(7, obt_s, truth(obt_s) + rng.normal(0, 20e-6, obt_s.size), 20e-6,
                      interior)
    msg = from_block(dataclasses.replace(solution, mean_rate=3e-6, min_rate=2.5e-6,
                                         max_rate=3.5e-6, quality=2))
    rows = {r.key: r for r in panels()["/hipcal/clock/solution"].rows(msg)}
    mid = 0.5 * (msg.obt_start_ticks + msg.obt_end_ticks) / 230400.0
    value, sigma = offset_s(to_block(msg), np.array([mid]))
    assert rows["TT − OBT at mid-orbit"].value == pytest.approx(float(value[0]))
    assert rows["TT − OBT at mid-orbit"].sigma == pytest.approx(float(sigma[0]))
    assert rows["mean rate"].value == pytest.approx(3.0) and rows["mean rate"].unit == "µs/s"
    assert rows["rate range"].value == pytest.approx(1.0)
    assert rows["rms residual"].value == pytest.approx(20.0)
    assert rows["quality"].value == "single station"
    assert rows["tags used / rejected"].value == f"{obt_s.size} / 0"


def test_bridged_delay_panel_shows_the_stretch_and_its_solution():
    """The clock's bridged delays (issue 26): correction in ms with its σ, the stretch in h,
    the orbit and revision of the clock solution that gave it."""
    msg = StationDelayCalibration(reference_station="ODW+PER", station="GDS", utc_s=T0,
                                  relative_delay_s=-0.0312, sigma_s=190e-6, n_samples=812,
                                  method="clock_bridge", valid_from_utc_s=T0,
                                  valid_to_utc_s=T0 + 5400.0, orbit=1294, revision=2)
    msg.header.stamp.sec = int(T0)
    p = panels()["/hipcal/clock/station_delays"]
    rows = {r.key: r for r in p.rows(msg)}
    assert p.node == "clock" and p.orbit(msg) == 1294
    assert rows["relative delay"].value == pytest.approx(-31.2)
    assert rows["relative delay"].sigma == pytest.approx(0.19)
    assert rows["relative delay"].value_text() == "-31.2000 ± 0.19 ms"
    assert rows["stretch"].value == pytest.approx(1.5) and rows["stretch"].unit == "h"
    assert rows["station"].value == "GDS vs ODW+PER"
    assert rows["method"].value == "clock_bridge" and rows["revision"].value == 2
