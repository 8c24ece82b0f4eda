"""The torque fit's covariance (fit._sandwich) on synthetic arrays: a term whose column is
concentrated in a few time blocks (as the perigee's gravity gradient and field make the ratios
and moments) takes part of those blocks' correlated errors into the solution, so its fitted
residuals' scores lack them; the leave-one-block-out covariance must still match the scatter
of the estimates over many noise draws (batch means of the residual scores gave 1.18 x)."""
import numpy as np

from hipcal_ros.calibrations.torque import fit as F


def _draw(seed):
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
    cov = F._sandwich(design, np.arange(3), m_inv, {0: y - a @ x}, {0: np.ones(n, bool)},
                      {0: np.ones(n)}, t, 300.0)
    return x, np.sqrt(np.diag(cov))


def test_block_concentrated_term_formal_error_matches_scatter():
    xs, sig = (np.array(v) for v in zip(*[_draw(s) for s in range(300)]))
    ratio = xs.std(axis=0) / np.sqrt(np.mean(sig**2, axis=0))   # truth is 0 for every term
    z_rms = np.sqrt(np.mean((xs / sig) ** 2, axis=0))
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)
    # scatter / formal error: 1 is honest; 300 draws give ~4 % of statistical spread
    assert 0.85 < ratio[1] < 1.1, ratio
    assert z_rms[1] < 1.25, z_rms
    assert np.all((0.88 < ratio[[0, 2]]) & (ratio[[0, 2]] < 1.12)), ratio
