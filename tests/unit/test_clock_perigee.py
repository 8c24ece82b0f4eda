"""The clock's rate step at a perigee passage (issue 23 item 2), on synthetic arrays: the
spacecraft heats up within minutes there (seed 8.2, Figure 8.7), mostly in a gap of the data,
and a smooth spline spreads that step of the rate over a knot interval on each side: at the
untagged OBT of the gap it was up to 180 us off at z ~ 5.7 (10 days from 1990-06-01, seed 21),
in no formal error. The step's size from the data (the same data fitted with a knot of
multiplicity 3 at the perigee, :func:`knot_vector`'s ``kinks_s``, whose curvature prior leaves
the kink itself alone, :func:`spline_normal_equations`) and the smooth fit's error for such a
step go into the covariance (:func:`kink_cover`); the curve stays the same."""
import numpy as np
import pytest
from scipy.interpolate import BSpline

from helpers.clock_gaps_synth import CURVATURE, END_S, FORMAT_S, GAPS, NOISE_S, SPACING_S, tags
from hipcal_ros.estimators.clock_spline import (
    DEGREE,
    fit_spline,
    gap_wander,
    kink_cover,
    kink_jumps,
    kinks_of,
    knot_vector,
    spline_normal_equations,
)

HEATING_S = 240.0       # the rate's step takes a few minutes (perigee altitude +-50 km)


def offset(x, perigees, steps):
    """A drift and a bend, and at each perigee the rate stepping by ``steps`` over
    HEATING_S (a ramp of the rate: the offset's kink rounded over those minutes), s."""
    out = 0.01 + 1e-6 * x + 3e-4 * np.sin(2 * np.pi * x / 20000.0)
    for p, d in zip(perigees, steps):
        u = np.clip(x - (p - HEATING_S / 2), 0.0, HEATING_S)
        out = out + d * (u ** 2 / (2 * HEATING_S) + np.maximum(x - (p + HEATING_S / 2), 0.0))
    return out


def test_a_kink_is_a_knot_of_multiplicity_three_and_the_prior_leaves_it_alone():
    knots = knot_vector(0.0, 20000.0, np.array([15000.0]), 2000.0, kinks_s=[7100.0])
    assert np.sum(knots == 7100.0) == DEGREE and np.sum(knots == 15000.0) == DEGREE + 1
    assert kinks_of(knots).tolist() == [7100.0]
    assert not np.any(np.abs(knots - 7100.0) < 500.0) or np.all(
        knots[np.abs(knots - 7100.0) < 500.0] == 7100.0)   # no uniform knot beside it
    # |x - 7100 s| (a kink there): the curvature prior sees no more of it than of the line
    # x - 7100 s (whose control polygon bends at the pieces' ends only, as it always did, by
    # the slope's square)
    x = np.linspace(0.0, 14999.0, 3000)
    design, _, prior, _ = spline_normal_equations(x, x, knots, CURVATURE)
    grid = np.linspace(0.0, 14999.0, 5000)
    basis = BSpline.design_matrix(grid, knots, DEGREE).toarray()
    bend, *_ = np.linalg.lstsq(basis, 1e-4 * np.sin(grid / 3000.0), rcond=None)
    energy = []
    for f in (3e-7 * (grid - 7100.0), 3e-7 * np.abs(grid - 7100.0)):
        c, *_ = np.linalg.lstsq(basis, f, rcond=None)
        energy.append(c @ prior @ c)
    assert abs(energy[1] - energy[0]) < 1e-9 * (bend @ prior @ bend)
    # the slope's jump there is read back from the coefficients
    f = 1e-6 * grid - 3e-7 * np.maximum(grid - 7100.0, 0.0)
    c, *_ = np.linalg.lstsq(basis, f, rcond=None)
    jump, row = kink_jumps(knots, c, 6000.0, 8000.0)
    assert jump == pytest.approx(-3e-7, rel=1e-6) and row @ c == pytest.approx(-3e-7, rel=1e-3)
    # without kinks the knot vector and the prior are what they were
    plain = knot_vector(0.0, 20000.0, np.array([15000.0]), 2000.0)
    assert np.array_equal(plain, knot_vector(0.0, 20000.0, np.array([15000.0]), 2000.0,
                                             kinks_s=[]))


@pytest.fixture(scope="module")
def gaps_z():
    """z at every untagged OBT of the gaps over draws of a clock whose rate steps at a
    perigee in each gap: the smooth fit with the gaps' wander (its level from the data), and
    with the perigee steps' cover too."""
    rng = np.random.default_rng(24)
    x = tags()
    used = np.ones(x.size, bool)
    probe = np.concatenate([np.arange(a + FORMAT_S, b, FORMAT_S) for a, b in GAPS])
    out: dict[bool, list] = {False: [], True: []}
    smooth_knots = knot_vector(0.0, END_S, np.zeros(0), SPACING_S)
    for _ in range(12):
        perigees = [a + rng.uniform(0.2, 0.8) * (b - a) for a, b in GAPS]
        steps = rng.choice([-1.0, 1.0], len(GAPS)) * rng.uniform(1e-7, 4e-7, len(GAPS))
        y = offset(x, perigees, steps) + rng.normal(0, NOISE_S, x.size)
        truth = offset(probe, perigees, steps)
        fit = fit_spline(x, y, used, smooth_knots, CURVATURE, SPACING_S)
        k2, c2, cov2 = gap_wander(fit, np.linalg.inv(fit.information), x, used, used, [],
                                  120.0, 0.0)
        kinked = fit_spline(x, y, used, knot_vector(0.0, END_S, np.zeros(0), SPACING_S,
                                                    kinks_s=perigees),
                            CURVATURE, SPACING_S, kink_sigma=3.3e-7)
        k3, c3, cov3 = kink_cover(fit, k2, c2, cov2, x, kinked)
        assert np.sum(np.isin(k3, perigees)) == DEGREE * len(GAPS)
        for covered, (kn, c, cov) in ((False, (k2, c2, cov2)), (True, (k3, c3, cov3))):
            basis = BSpline.design_matrix(probe, kn, DEGREE).toarray()
            sigma = np.sqrt(np.einsum("ij,jk,ik->i", basis, cov, basis))
            out[covered].append((basis @ c - truth) / sigma)
        # the same curve
        assert BSpline(k3, c3, DEGREE)(probe) == pytest.approx(
            BSpline(k2, c2, DEGREE)(probe), abs=1e-12)
    return {k: np.abs(np.concatenate(v)) for k, v in out.items()}


def test_a_smooth_spline_across_a_perigee_step_is_optimistic_in_the_gap(gaps_z):
    z = gaps_z[False]
    within = [np.mean(z <= k) for k in (1, 2, 3)]
    # as the audit found at untagged OBT (43-59 / 78-89 / 92.5-95.8 %, rms z 1.35-1.70);
    # here 54 / 85 / 98 %, rms z 1.34 (the smooth curve itself is the same in both)
    assert within[0] < 0.6 and within[1] < 0.9, within
    assert np.sqrt(np.mean(z ** 2)) > 1.2, np.sqrt(np.mean(z ** 2))


def test_with_the_perigee_steps_cover_the_gaps_errors_are_gaussian(gaps_z):
    z = gaps_z[True]
    within = [np.mean(z <= k) for k in (1, 2, 3)]
    # here 66 / 95 / 100 %, rms z 1.05
    assert within[0] >= 0.63 and within[1] >= 0.93 and within[2] >= 0.99, within
    assert 0.6 < np.sqrt(np.mean(z ** 2)) < 1.2, np.sqrt(np.mean(z ** 2))
