"""The reconstructed attitude is a fit to star-transit-like measurements (issue 9): its errors
are at the seed's levels, correlated from frame to frame, and larger where stars are fewer."""
import glob

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS
from hipcal_ros.mission.geometry import quat_conj, quat_mul, quat_to_rotvec
from hipcal_ros.sim.reconstruction import spline_knots, usable_knots
from hipcal_ros.sim.run import simulate


@pytest.fixture(scope="module")
def errors(tmp_path_factory):
    out = tmp_path_factory.mktemp("recon") / "run"
    simulate(out, 0.5, 9, progress=False)
    data = [np.load(f) for f in sorted(glob.glob(str(out / "truth" / "series" / "*.npz")))]
    s = {n: np.concatenate([d[n] for d in data])
         for n in ("frame_obt_ticks", "w_true_rad_s", "q_true", "spin_phase_rad")}
    with AnyReader([out / "raw"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/hipparcos/att/reconstructed"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    ticks = np.concatenate([m.obt_ticks for m in msgs])
    q = np.stack([np.concatenate([getattr(m, a) for m in msgs]) for a in ("qx", "qy", "qz", "qw")], 1)
    w = np.stack([np.concatenate([getattr(m, a) for m in msgs])
                  for a in ("wx_rad_s", "wy_rad_s", "wz_rad_s")], 1)
    k = np.searchsorted(s["frame_obt_ticks"] + FRAME_TICKS // 2, ticks)
    d_angle = quat_to_rotvec(quat_mul(quat_conj(s["q_true"][k]), q)) / ARCSEC_RAD
    d_rate = (w - s["w_true_rad_s"][k]) / ARCSEC_RAD
    return ticks, d_angle, d_rate, s["spin_phase_rad"][k]


def test_rate_errors_at_the_seeds_level_and_correlated(errors):
    ticks, d_angle, d_rate, _ = errors
    rms = np.sqrt(np.median(d_rate**2, axis=0))         # robust: tails near firings
    assert np.all(rms[:2] < 0.03) and rms[2] < 0.005     # arcsec/s (seed 8.4: 0.01-0.02 after a firing)
    assert np.all(np.std(d_rate, axis=0) > 5e-4)         # not truth plus nothing
    consecutive = np.diff(ticks) == FRAME_TICKS
    for axis in range(3):
        r = np.corrcoef(d_rate[:-1, axis][consecutive], d_rate[1:, axis][consecutive])[0, 1]
        assert r > 0.5                                   # correlated over a knot interval
    assert np.median(np.abs(d_angle)) < 0.1              # arcsec


def test_fewer_stars_worse_attitude(errors):
    _, d_angle, _, phase = errors
    density = 1 + 0.6 * np.cos(2 * phase)
    sparse, dense = density < 0.7, density > 1.3
    z = np.abs(d_angle[:, 2])
    assert np.median(z[sparse]) > 1.2 * np.median(z[dense])


def test_knots_keep_data_in_every_span():
    rng = np.random.default_rng(2)
    t = np.sort(rng.uniform(0, 3600, 300))
    t = t[(t < 1000) | (t > 1130)]                       # a gap in the stars
    knots = usable_knots(t, spline_knots(0.0, 3600.0, 60.0))
    edges = np.unique(knots)
    assert np.all(np.histogram(t, edges)[0] >= 2)
