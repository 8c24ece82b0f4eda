"""The torque core on one simulated day (seed 3 from 1991-03-05: orbits 1294 and 1295, an
eclipse at perigee in each, de-storages of gyros 3 and 4 in 1295): the raw bag as written,
read back; the truth only for OBT -> UTC (stand-in for the clock solution), the de-storage
times (stand-in for GyroDestorage) and the comparison."""
import numpy as np
import pytest

from hipcal_ros.calibrations.torque.effects import gyro_induced_torque_unm
from hipcal_ros.calibrations.torque.fit import TERMS, calibrate_orbit
from hipcal_ros.mission.constants import ARCSEC_RAD
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth
from tests.helpers.torque_sim import FRAME_S, orbit_inputs, read_raw


@pytest.fixture(scope="module")
def day(tmp_path_factory):
    out = tmp_path_factory.mktemp("torque_sim")
    simulate(out, 1.0, 3, progress=False)
    truth = load_truth(out / "truth")
    raw = read_raw(out / "raw")
    spins, runs = [], []
    for line in (out / "truth" / "events.csv").read_text().splitlines()[1:]:
        kind, utc, gyro, _ = line.split(",", 3)
        if kind == "gyro_destorage":   # true spin-up start; 60 s spins, 3600 s run
            t = float(utc)
            spins += [(t - 5, t + 65), (t + 3655, t + 3725)]
            runs.append((t + 60, t + 3660, int(gyro)))
    return truth, raw, spins, runs


def solve(day, orbit):
    truth, raw, spins, runs = day
    o = orbit_inputs(raw, truth, orbit)
    inside = [r for r in runs if o["start_utc_s"] < r[0] < o["end_utc_s"]]
    sol = calibrate_orbit(orbit, o["utc_s"], o["w"], o["q"], o["pos_m"], o["sunlit"],
                          frame_s=FRAME_S, firing_utc_s=o["firing_utc_s"], spin_intervals=spins,
                          gyro_intervals=[r[:2] for r in inside])
    return sol, o, inside


def test_orbit_without_destorage_within_3_sigma(day):
    truth = day[0].torques
    sol, _, _ = solve(day, 1294)
    assert sol.n_used > 10000 and sol.quality == 0, sol.reason
    z = np.array([(sol.value(t) - truth.value(1294, t)) / sol.sigma(t) for t in TERMS])
    assert np.all(np.abs(z) < 3), dict(zip(TERMS, np.round(z, 2)))
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.5
    miss = np.abs(sol.inertia_ratio - truth.inertia_ratio)
    assert np.all((miss < 0.01 * np.abs(truth.inertia_ratio)) | (miss < 3 * sol.inertia_ratio_sigma))
    assert np.abs(sol.magnetic_moment_am2[1:] - truth.magnetic_moment_am2[1:]).max() < 0.1
    assert abs(sol.eclipse_magnetic_moment_z_am2 - truth.eclipse_magnetic_moment_z_am2) < 0.1
    assert sol.hits == []


def test_orbit_with_destorages_gives_gyro_4_offsets_and_the_constants(day):
    """Section 8.6 on the simulator: gyro 4 running beside the others moves the x and y
    constants by the seed's 2.200 and 3.305 mas/s^2 (the scenario's momentum), -5.70 and
    -9.45 uN m; the orbit's constants with the rotors' time share are the truth's."""
    truth = day[0].torques
    sol, o, inside = solve(day, 1295)
    assert [r[2] for r in inside] == [3, 4]
    assert sol.quality & 4      # the eclipse at perigee is mostly outside telemetry: fixed
    assert np.isnan(sol.eclipse_magnetic_moment_z_am2)
    spin = 168.75 * ARCSEC_RAD
    diag = np.diag(truth.inertia_kg_m2)
    h4 = np.array([-0.011540, 0.006966])
    expect = np.array([spin * h4[1] / diag[0], -spin * h4[0] / diag[1]])
    off = sol.gyro_offsets[1]
    assert np.all(np.abs(off["offset_rad_s2"] - expect) < 3 * off["sigma_rad_s2"] + 0.005 * np.abs(expect))
    assert gyro_induced_torque_unm(off["offset_rad_s2"], truth.inertia_kg_m2) == pytest.approx(
        [-5.70, -9.45], abs=0.05)
    share = (3600.0 + 60.0) / (o["end_utc_s"] - o["start_utc_s"])
    for k, term in enumerate(["x:const", "y:const"]):
        total = sol.value(term) + share * sum(g["offset_rad_s2"][k] for g in sol.gyro_offsets)
        sigma = np.hypot(sol.sigma(term), share * np.hypot(*[g["sigma_rad_s2"][k] for g in sol.gyro_offsets]))
        assert abs(total - truth.value(1295, term)) < 3 * sigma, (term, (total - truth.value(1295, term)) / sigma)
    others = [t for t in TERMS if t not in ("x:const", "y:const")]
    z = np.array([(sol.value(t) - truth.value(1295, t)) / sol.sigma(t) for t in others])
    assert np.all(np.abs(z) < 3), dict(zip(others, np.round(z, 2)))
    miss = np.abs(sol.inertia_ratio - truth.inertia_ratio)
    assert np.all((miss < 0.01 * np.abs(truth.inertia_ratio)) | (miss < 3 * sol.inertia_ratio_sigma))
