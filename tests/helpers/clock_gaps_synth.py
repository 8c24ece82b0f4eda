"""A synthetic orbit of tags with gaps for the clock's gap and perigee tests (test_clock_gaps,
test_clock_perigee): formats every 10.7 s, four gaps of 25-40 min, a last tag 1500 s before
the orbit's end, white noise of 0.2 ms and the stage's curvature prior and knot spacing."""
import numpy as np
from scipy.interpolate import BSpline

from hipcal_ros.estimators.clock_spline import DEGREE

NOISE_S = 2e-4
CURVATURE = 3e-10
FORMAT_S = 10.6667
GAPS = [(6000.0, 8000.0), (15000.0, 17500.0), (24000.0, 25500.0), (31000.0, 33000.0)]
END_S = 38000.0          # last tag; the domain (the orbit's span) reaches 39500 s
SPACING_S = 1800.0


def tags():
    """OBT of every tag, s: a format every FORMAT_S outside GAPS."""
    x = np.arange(0.0, END_S, FORMAT_S)
    keep = np.ones(x.size, bool)
    for a, b in GAPS:
        keep &= ~((x > a) & (x < b))
    return x[keep]


def sigma_at(knots, covariance, x):
    """Formal error of the spline (``knots``, coefficients' ``covariance``) at ``x``, s."""
    basis = BSpline.design_matrix(x, knots, DEGREE).toarray()
    return np.sqrt(np.einsum("ij,jk,ik->i", basis, covariance, basis))
