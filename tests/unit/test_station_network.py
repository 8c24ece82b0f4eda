"""The hand-over network (time_tagging.network_delays) on synthetic hand-over graphs: a chain
through a non-reference station, a loop, a station no path ties to a reference, and the formal
errors honest against a Monte Carlo of the observations."""
import numpy as np

from hipcal_ros.estimators.time_tagging import network_delays

# nodes of the synthetic stretch
GDS, KRU, ODW, PER = 0, 1, 2, 3
REFERENCE = np.array([False, False, True, True])


def test_a_chain_through_kourou_ties_goldstone_with_the_sum_and_errors_in_quadrature():
    # GDS -> KRU: KRU - GDS = 2 ms (30 us); KRU -> ODW: ODW - KRU = -5 ms (40 us)
    delay, sigma, tied = network_delays(4, [GDS, KRU], [KRU, ODW], [2e-3, -5e-3],
                                        [30e-6, 40e-6], REFERENCE)
    assert tied.all()
    np.testing.assert_allclose(delay[[KRU, ODW, PER]], [5e-3, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(delay[GDS], 3e-3, atol=1e-15)
    np.testing.assert_allclose(sigma[GDS], np.hypot(30e-6, 40e-6), rtol=1e-12)
    np.testing.assert_allclose(sigma[KRU], 40e-6, rtol=1e-12)
    assert sigma[ODW] == 0.0 and sigma[PER] == 0.0


def test_a_loop_gives_the_weighted_mean_of_its_paths():
    # GDS tied to ODW directly (100 us) and through KRU (30 us + 40 us = 50 us in quadrature)
    rel = [1.0e-3, 2.0e-3, -5.1e-3]     # ODW -> GDS, GDS -> KRU, KRU -> ODW
    sig = [100e-6, 30e-6, 40e-6]
    delay, sigma, tied = network_delays(4, [ODW, GDS, KRU], [GDS, KRU, ODW], rel, sig, REFERENCE)
    direct, direct_sigma = 1.0e-3, 100e-6
    chained, chained_sigma = 5.1e-3 - 2.0e-3, np.hypot(30e-6, 40e-6)
    w = np.array([direct_sigma, chained_sigma]) ** -2.0
    np.testing.assert_allclose(delay[GDS], (w @ [direct, chained]) / w.sum(), rtol=1e-12)
    np.testing.assert_allclose(sigma[GDS], w.sum() ** -0.5, rtol=1e-12)
    assert tied.all()


def test_a_station_no_path_reaches_is_left_uncalibrated():
    # GDS and KRU hand over to each other only; ODW and PER hand over between themselves
    delay, sigma, tied = network_delays(4, [GDS, ODW], [KRU, PER], [2e-3, 0.1e-3],
                                        [30e-6, 40e-6], REFERENCE)
    assert tied.tolist() == [False, False, True, True]
    assert np.isnan(delay[[GDS, KRU]]).all() and np.isnan(sigma[[GDS, KRU]]).all()
    assert delay[ODW] == 0.0 and delay[PER] == 0.0
    # a node on several hand-overs is tied if any of them reaches a reference, whatever the
    # order of the hand-overs: KRU from a fifth station's pass (itself untied) and from ODW
    for edges in ([[4, KRU], [ODW, KRU]], [[ODW, KRU], [4, KRU]]):
        e = np.array(edges)
        _, _, tied = network_delays(5, e[:, 0], e[:, 1], [1e-3, 2e-3], [30e-6] * 2,
                                    np.append(REFERENCE, False))
        assert tied.tolist() == [False, True, True, True, True]
    # no hand-over at all: every reference tied, nothing else
    delay, sigma, tied = network_delays(4, [], [], [], [], REFERENCE)
    assert tied.tolist() == REFERENCE.tolist()


def test_the_formal_errors_hold_the_scatter_of_the_solutions():
    # a longer network: 6 non-reference passes between two references, with a loop
    rng = np.random.default_rng(8)
    fixed = np.array([True, False, False, False, False, False, False, True])
    true = np.array([0.0, 3e-3, -1e-3, 4e-3, 2e-3, -2e-3, 1e-3, 0.0])
    first = np.array([0, 1, 2, 3, 4, 5, 6, 1, 3])
    second = np.array([1, 2, 3, 4, 5, 6, 7, 4, 6])
    sig = rng.uniform(20e-6, 80e-6, first.size)
    sols = []
    for _ in range(400):
        obs = true[second] - true[first] + rng.normal(0.0, sig)
        delay, sigma, tied = network_delays(8, first, second, obs, sig, fixed)
        sols.append(delay)
    z = (np.array(sols)[:, ~fixed] - true[~fixed]) / sigma[~fixed]
    assert tied.all()
    rms = np.sqrt(np.mean(z ** 2, axis=0))
    assert ((rms > 0.85) & (rms < 1.15)).all(), rms


def test_the_references_own_errors_reach_every_delay_tied_through_them():
    # issue 23.4: each reference pass's true delay is off by an error of a-priori size (ODW
    # 20 us, PER 30 us) that the network takes as 0; the values stay, the errors take it in
    rng = np.random.default_rng(9)
    first, second = np.array([ODW, KRU, PER]), np.array([KRU, GDS, GDS])
    sig = np.full(3, 40e-6)
    a_priori = np.array([0.0, 0.0, 20e-6, 30e-6])
    true = np.array([3e-3, 1e-3, 0.0, 0.0])
    _, bare, _ = network_delays(4, first, second, [0.0] * 3, sig, REFERENCE)
    _, sigma, _ = network_delays(4, first, second, [0.0] * 3, sig, REFERENCE, a_priori)
    assert sigma[ODW] == 20e-6 and sigma[PER] == 30e-6
    assert (sigma[[GDS, KRU]] > bare[[GDS, KRU]] * 1.1).all()
    errors = []
    for _ in range(2000):
        e = rng.normal(0.0, a_priori)          # the pass's true reference errors
        world = true + e
        obs = world[second] - world[first] + rng.normal(0.0, sig)
        delay, again, _ = network_delays(4, first, second, obs, sig, REFERENCE, a_priori)
        np.testing.assert_array_equal(again, sigma)
        errors.append(delay - world)
    rms = np.sqrt(np.mean(np.array(errors) ** 2, axis=0)) / sigma
    assert ((rms > 0.93) & (rms < 1.07)).all(), rms
