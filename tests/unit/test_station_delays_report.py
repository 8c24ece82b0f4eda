"""Issue 26: report Figure 8.4 draws hand-over and bridged corrections apart (own markers, error
bars, the latest revision of each orbit's bridges), and the summary's table gives each
station's share of formats by delay source; on blocks made here."""
import dataclasses

import matplotlib

matplotlib.use("Agg")
import matplotlib.figure  # noqa: E402
import numpy as np  # noqa: E402

from hipcal_ros.blocks import StationDelayCalibration  # noqa: E402
from hipcal_ros.calibrations.timetag.report import (  # noqa: E402
    BRIDGES,
    CORRECTED,
    DELAYS,
    station_delay_sources,
    station_delays_8_4,
)
from unit.test_corrected_times import T0, bridge, formats  # noqa: E402


def handover(station, reference):
    return StationDelayCalibration(
        stamp_utc_ns=0, reference_station=reference, station=station, utc_s=T0 + 40.0,
        relative_delay_s=0.021, sigma_s=4e-5, n_samples=50, method="handover",
        valid_from_utc_s=T0 + 40.0, valid_to_utc_s=T0 + 50.0)


def test_figure_8_4_draws_hand_overs_and_the_bridges_in_force_as_two_series():
    old = bridge("GDS", T0 + 60.0, T0 + 90.0, 0.040, 1e-4, 3, 0)
    data = {DELAYS: [handover("GDS", "ODW"), handover("KRU", "GDS")],
            BRIDGES: [old, dataclasses.replace(old, relative_delay_s=0.048, revision=1),
                      bridge("KRU", T0 + 100.0, T0 + 110.0, -0.0004, 9e-5, 4, 0)],
            CORRECTED: [formats()]}
    fig = matplotlib.figure.Figure()
    plotted = station_delays_8_4(fig, data, None)
    # KRU - GDS is a chained tie, not against a reference: in the hand-over figure only
    assert plotted == {"GDS hand-over": 1, "GDS bridge": 1, "KRU bridge": 1}
    ax = fig.axes[0]
    markers = {line.get_marker() for line in ax.lines if line.get_marker() not in (None, "None")}
    assert {"o", "D"} <= markers
    assert len(ax.containers) == 3          # each series with its error bars


def test_the_source_table_gives_each_stations_shares():
    data = {CORRECTED: [formats()], BRIDGES: [bridge("GDS", T0 + 60.0, T0 + 90.0, 0.048, 8e-5,
                                                     3, 0)]}
    t = station_delay_sources(data, None)
    by = {v[0]: v[1:] for v in t.values}
    assert by["GDS"][0] == 6 and np.allclose(by["GDS"][1:], [0, 2 / 6, 4 / 6, 0])
    assert np.allclose(by["ODW"][1:], [1, 0, 0, 0]) and np.allclose(by["KRU"][1:], [0, 0, 0, 1])
