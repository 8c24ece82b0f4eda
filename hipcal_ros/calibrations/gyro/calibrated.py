"""Calibrated inertial rates from the running gyros (the use the seed's calibration served: the
real-time attitude determination)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GyroCalibrationTerms:
    """What the rates need of one gyro's calibration: eq. 8.2's response (3,) and drift
    (rad/s), their covariance (4, 4) (response x, y, z, drift), and the noise (rad/s)."""
    gyro_id: int
    response: np.ndarray
    drift_rad_s: float
    covariance: np.ndarray
    noise_rad_s: float


@dataclass(frozen=True)
class CalibratedRates:
    """Per frame: ``obt_ticks`` (start of the readings), ``omega_rad_s`` (n, 3), their
    covariance ``cov_rad2_s2`` (n, 6: xx, yy, zz, xy, xz, yz), ``n_gyros`` used per frame;
    frames with fewer than three gyros are NaN."""
    obt_ticks: np.ndarray
    omega_rad_s: np.ndarray
    cov_rad2_s2: np.ndarray
    n_gyros: np.ndarray

    def covariance(self) -> np.ndarray:
        """The (n, 3, 3) matrices."""
        c = self.cov_rad2_s2
        return np.stack([np.stack([c[:, 0], c[:, 3], c[:, 4]], -1),
                         np.stack([c[:, 3], c[:, 1], c[:, 5]], -1),
                         np.stack([c[:, 4], c[:, 5], c[:, 2]], -1)], -2)


def calibrated_rates(obt_ticks, readings_rad_s, usable, terms, *, with_calibration_error=True):
    """Inertial rates per frame from the gyros' readings with a given calibration: eq. 8.2
    (seed 8.3), g_k = A_k w + d_k, inverted by weighted least squares over the gyros that read
    in the frame, w = (A' W A)^-1 A' W (g - d), W = diag(1 / noise_k^2).

    The covariance holds the readings' noise, (A' W A)^-1, and (``with_calibration_error``)
    the calibration's own errors carried through: dw = -(A' W A)^-1 A' W (dA w + dd), with
    each gyro's (response, drift) covariance; these are common to all frames of an orbit.

    Parameters
    ----------
    obt_ticks : (n,) int
        Frame (reading start) OBT, common to the gyros.
    readings_rad_s : (n, k)
        Each gyro's reading as a rate (NaN where it has none).
    usable : (n, k) bool
        Readings to use (not in bursts, de-storages, ...).
    terms : sequence of k :class:`GyroCalibrationTerms`

    Returns
    -------
    CalibratedRates
    """
    g = np.asarray(readings_rad_s, float)
    ok = np.asarray(usable, bool) & np.isfinite(g)
    n, k = g.shape
    A = np.stack([np.asarray(t.response, float) for t in terms])            # (k, 3)
    d = np.array([t.drift_rad_s for t in terms])
    wts = np.where(ok, 1.0 / np.array([t.noise_rad_s for t in terms]) ** 2, 0.0)   # (n, k)
    normal = np.einsum("nk,ki,kj->nij", wts, A, A)
    count = ok.sum(axis=1)
    good = count >= 3
    good &= np.abs(np.linalg.det(np.where(good[:, None, None], normal, np.eye(3)))) > 0
    inv = np.full((n, 3, 3), np.nan)
    inv[good] = np.linalg.inv(normal[good])
    rhs = np.einsum("nk,ki,nk->ni", wts, A, np.where(ok, g - d, 0.0))
    omega = np.einsum("nij,nj->ni", inv, rhs)
    cov = inv.copy()
    if with_calibration_error:
        # per gyro: d w / d (A_k, d_k) = -inv A_k^T w_k [w, 1]
        ext = np.concatenate([np.where(np.isfinite(omega), omega, 0.0), np.ones((n, 1))], axis=1)
        for j, t in enumerate(terms):
            gain = -inv @ A[j] * wts[:, j][:, None]                        # (n, 3)
            var = np.einsum("ni,ij,nj->n", ext, np.asarray(t.covariance, float), ext)
            cov = cov + gain[:, :, None] * gain[:, None, :] * var[:, None, None]
    six = np.stack([cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2], cov[:, 0, 1], cov[:, 0, 2],
                    cov[:, 1, 2]], axis=1)
    omega[~good] = np.nan
    six[~good] = np.nan
    return CalibratedRates(np.asarray(obt_ticks, np.int64), omega, six, count)
