"""Torques on the true attitude: the simulator's first-order move of the torques from the
nominal attitude to one up to 10' off it matches evaluating them there."""
import numpy as np

from hipcal_ros.mission.constants import DAY_S, MISSION_DAY0_UTC_S
from hipcal_ros.mission.geometry import quat_from_rotvec, quat_mul, sun_geocentric_m
from hipcal_ros.sim.attitude import external_torques, nominal_attitude, true_attitude_corrections
from hipcal_ros.sim.orbit import TruthOrbit
from hipcal_ros.sim.scenario import load


def test_corrections_match_torques_evaluated_on_the_offset_attitude():
    sc = load()
    t0 = MISSION_DAY0_UTC_S + 800 * DAY_S
    orbit = TruthOrbit(sc["orbit"], t0, t0 + DAY_S, MISSION_DAY0_UTC_S + 219 * DAY_S)
    perigee = orbit.perigees(t0, t0 + DAY_S)[0]
    t = perigee + np.linspace(-3000, 3000, 400)          # gravity gradient at its strongest
    pos, _ = orbit.state(t)
    sun, d_au = sun_geocentric_m(t)
    q_nom = nominal_attitude(t, sun, sc["attitude"], MISSION_DAY0_UTC_S)
    inertia = np.asarray(sc["attitude"]["inertia_kg_m2"])
    sunlit = np.ones(len(t))
    args = (pos, sun, d_au, sunlit, np.zeros(len(t), bool), 800.0, inertia, sc["torques"], t)
    _, parts0, omega0, lin = external_torques(q_nom, *args)
    rng = np.random.default_rng(3)
    error = rng.uniform(-1, 1, (len(t), 3)) * 10 / 60 * np.pi / 180     # up to 10'
    q_true = quat_mul(q_nom, quat_from_rotvec(error))
    _, parts1, omega1, _ = external_torques(q_true, *args)
    corr, d_omega = true_attitude_corrections(lin, slice(None), error, inertia)
    dphase = np.angle(np.exp(1j * (omega1 - omega0)))
    assert np.abs(d_omega - dphase).max() < 2e-5          # rad: second order in 3e-3
    for key in ("solar", "other_harmonics", "gravity_gradient", "magnetic"):
        change = parts1[key] - parts0[key]
        miss = np.abs(parts0[key] + corr[key] - parts1[key]).max()
        assert miss < 0.05 * np.abs(change).max() + 1e-12, key
        assert np.abs(change).max() > 0                    # the attitude does matter
