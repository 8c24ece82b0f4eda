"""The torque fit's covariance (fit._sandwich) on synthetic arrays: a term whose column is
concentrated in a few time blocks (as the perigee's gravity gradient and field make the ratios
and moments) takes part of those blocks' correlated errors into the solution, so its fitted
residuals' scores lack them; the leave-one-block-out covariance must still match the scatter
of the estimates over many noise draws (batch means of the residual scores gave 1.18 x).

And the adjacent blocks' cross term (fit._pairs_minus_singles, `covariance: pairs`): with noise that
is the derivative of smooth noise (as the accelerations are), adjacent blocks' scores are
negatively correlated and the plain jackknife is cautious; the pairs-minus-singles estimate
must bring the harmonics' 1-sigma coverage back near 68 %; and the default (fit._shrunk_cross_term,
`covariance: shrunk`) must do so while a term whose information sits in a few blocks (an
additional gyro's hour) stays honest draw by draw, where the full cross term is noise."""
import numpy as np
import pytest

from hipcal_ros.calibrations.torque import fit as F


def _draw(seed, method="jackknife"):
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n) * 2.0                                   # 6000 s: 20 blocks of 300 s
    perigee = np.exp(-0.5 * ((t - 3000.0) / 500.0) ** 2)     # slow, a few blocks wide
    a = np.column_stack([np.ones(n), perigee, np.sin(2 * np.pi * t / 640.0)])
    # noise correlated over 60 s (30 frames), as the derivative's window and the knots make it
    y = np.convolve(rng.normal(size=n + 29), np.ones(30) / np.sqrt(30), "valid")[:n]
    design = F._Design(["const", "perigee", "sin"])
    design.rows[0] = [np.arange(3), a, y, np.ones(n), 3]
    m_inv = np.linalg.inv(a.T @ a)
    x = m_inv @ a.T @ y
    # the leave-one-block-out leverage correction itself (shared by both methods); the
    # pairs' cross term is ~1.5 x cautious for the perigee term here (bench/README)
    cov, _n = F._sandwich(design, np.arange(3), m_inv, {0: y - a @ x}, {0: np.ones(n, bool)},
                          {0: np.ones(n)}, t, 300.0, method)
    return x, np.sqrt(np.diag(cov))


@pytest.mark.parametrize("method", ["jackknife", "shrunk"])
def test_block_concentrated_term_formal_error_matches_scatter(method):
    xs, sig = (np.array(v) for v in zip(*[_draw(s, method) for s in range(300)]))
    ratio = xs.std(axis=0) / np.sqrt(np.mean(sig**2, axis=0))   # truth is 0 for every term
    z_rms = np.sqrt(np.mean((xs / sig) ** 2, axis=0))
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)
    # scatter / formal error: 1 is honest; 300 draws give ~4 % of statistical spread
    assert 0.85 < ratio[1] < 1.1, ratio
    assert z_rms[1] < 1.25, z_rms
    assert np.all((0.88 < ratio[[0, 2]]) & (ratio[[0, 2]] < 1.12)), ratio


def _noise_fit(seed, interval=False, n=18000, period_s=3000.0):
    """36 000 s at 2 s (120 blocks of 300 s); a constant and two harmonics of period_s (and,
    with ``interval``, a sixth column: 1 for one hour, 12 of the 120 blocks, as an additional
    gyro's offset); noise the difference of white noise smoothed over 60 s (a Hann window of
    31 frames, the reconstruction's smooth error differentiated) plus white noise at 0.5. The
    least-squares estimate and :func:`F._sandwich`'s arguments but the estimator's name."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2.0
    ph = 2 * np.pi * t / period_s
    columns = [np.ones(n), np.sin(ph), np.cos(ph), np.sin(2 * ph), np.cos(2 * ph)]
    if interval:
        columns.append(((t >= 7200.0) & (t < 10800.0)).astype(float))
    a = np.column_stack(columns)
    k = a.shape[1]
    smooth = np.convolve(rng.normal(size=n + 31), np.hanning(31), "valid")
    y = np.diff(smooth) + 0.5 * rng.normal(size=n)
    design = F._Design([f"c{j}" for j in range(k)])
    design.rows[0] = [np.arange(k), a, y, np.ones(n), k]
    m_inv = np.linalg.inv(a.T @ a)
    x = m_inv @ a.T @ y
    return x, (design, np.arange(k), m_inv, {0: y - a @ x}, {0: np.ones(n, bool)},
               {0: np.ones(n)}, t, 300.0)


def _derivative_draw(seed):
    """:func:`_noise_fit` without the interval: the jackknife's and the pairs' estimates."""
    x, args = _noise_fit(seed)
    old, _ = F._sandwich(*args, "jackknife")
    new, n_neg = F._sandwich(*args, "pairs")
    return x, np.sqrt(np.diag(old)), np.sqrt(np.diag(new)), n_neg, new


def test_adjacent_block_cross_term_restores_coverage_for_derivative_noise():
    xs, s_old, s_new, n_neg, covs = (np.array(v) for v in zip(*[_derivative_draw(s)
                                                                 for s in range(120)]))
    assert np.all(np.isfinite(s_new)) and np.all(s_new > 0)
    # PSD by construction (the nearest correlation matrix to the estimate's)
    assert all(np.linalg.eigvalsh(c)[0] > -1e-12 * np.abs(c).max() for c in covs)
    old = np.mean(np.abs(xs / s_old) < 1)          # truth is 0 for every term
    new = np.mean(np.abs(xs / s_new) < 1)
    # 600 z values: the 1-sigma fraction's statistical spread is ~2 %
    assert old > 0.77, old
    assert 0.63 < new < 0.73, new
    ratio = xs.std(axis=0) / np.sqrt(np.mean(s_new**2, axis=0))
    assert np.all((0.8 < ratio) & (ratio < 1.2)), ratio


def _interval_draw(seed):
    """:func:`_noise_fit` with the one-hour interval column: the three estimates' sigmas."""
    x, args = _noise_fit(seed, interval=True)
    covs = {m: F._sandwich(*args, m)[0] for m in ("jackknife", "pairs", "shrunk")}
    return x, {m: np.sqrt(np.diag(c)) for m, c in covs.items()}, covs["shrunk"]


def test_shrunk_cross_term_is_honest_for_harmonics_and_a_few_block_interval():
    draws = [_interval_draw(s) for s in range(120)]
    xs = np.array([d[0] for d in draws])                      # truth is 0 for every term
    z = {m: xs / np.array([d[1][m] for d in draws]) for m in ("jackknife", "pairs", "shrunk")}
    assert all(np.linalg.eigvalsh(d[2])[0] > -1e-12 * np.abs(d[2]).max() for d in draws)
    # the harmonics (480 z values, ~2 % of statistical spread): the jackknife cautious, the
    # shrunk cross term near 68 %
    assert np.mean(np.abs(z["jackknife"][:, 1:5]) < 1) > 0.76
    assert 0.63 < np.mean(np.abs(z["shrunk"][:, 1:5]) < 1) < 0.73
    # the hour's column: the full cross term's sigma drops to ~0.1 of the jackknife's by
    # chance (|z| up to ~6); shrunk by its ~12 effective blocks it stays honest draw by draw
    assert np.abs(z["pairs"][:, 5]).max() > 4.0
    box = z["shrunk"][:, 5]
    assert np.abs(box).max() < 3.5 and np.mean(np.abs(box) > 2.5) < 0.03, np.abs(box).max()
    sig = np.array([d[1]["shrunk"][5] for d in draws])
    assert 0.75 < xs[:, 5].std() / np.sqrt(np.mean(sig**2)) < 1.2


def test_leave_out_rank_test_finds_the_singular_rests_among_many():
    """The rank test's chunked Cholesky (halved where it fails) decides as the eigenvalues do,
    for singular rests anywhere in the stack, and leaves the stack as it was."""
    rng = np.random.default_rng(5)
    p, n = 12, 53
    a = rng.normal(size=(n, 3 * p, p))
    rests = np.einsum("nki,nkj->nij", a, a)
    singular = [0, 17, 18, 52]
    for i in singular:                       # rank p - 1: one direction left out
        v = rng.normal(size=p)
        proj = np.eye(p) - np.outer(v, v) / (v @ v)
        rests[i] = proj @ rests[i] @ proj
    before = rests.copy()
    ok = F._well_conditioned(rests)
    evals = np.linalg.eigvalsh(before)
    assert np.array_equal(ok, evals[:, 0] > 1e-10 * evals[:, -1])
    assert np.flatnonzero(~ok).tolist() == singular
    assert np.array_equal(rests, before)
