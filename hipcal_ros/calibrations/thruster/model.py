"""The thruster calibration's least-squares solution (seed 8.4, Table 8.3, Fig. 8.10) and the
velocity changes a calibration predicts per firing.

The measured change of an event (one frame's firings) on axis a is modelled as

    dw_a = sum_k [axis_k = a] s_k (alpha_k u_k - beta_k) + sum_{k in +z,-z} [a in x,y] c_ka (alpha_k u_k - beta_k)

over the thrusters k fired in it with an on-time u_k > 0 (s_k the thruster's sign): the seed's
"linear functions of the recorded on-times of the thrusters and an offset", one line per
thruster and sign, with the z thrusters' x and y changes proportional to their own z change.
gain = alpha, zero point = beta / alpha (|dw| = gain (units - zero point)). A zero-length
firing opens no valve (the zero point is a dead time: a firing shorter than it gives no
change), so it adds nothing to the change of its frame; its record is kept, its measured
change compared with the zero predicted.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .inputs import (
    FLAG_ARTIFICIAL,
    FLAG_AXIS_TWICE,
    FLAG_ON_TIME_RANGE,
    FLAG_UNKNOWN_THRUSTER,
    FLAGS_NOT_FITTED,
    N_THRUSTERS,
    THRUSTER_AXIS,
    THRUSTER_SIGN,
    FiringEvents,
)
from .measure import VelocityChanges

N_PARAMS = 16   # alpha (6), beta (6), c (+z x, +z y, -z x, -z y)
Z_THRUSTERS = (4, 5)

# quality bits of a calibration (CONTRACT.md: 0 nominal; one bit for a window cut short)
QUALITY_CUT_SHORT = 1 << 0               # set by the window logic: cut by a stop or the data end
QUALITY_UNDETERMINED = 1 << 1            # a thruster had too few firings: published as NaN
QUALITY_UNUSABLE_EXCLUDED = 1 << 2       # an out-of-margin stretch was excluded in the window
QUALITY_NOT_CONVERGED = 1 << 3           # Gauss-Newton did not settle
QUALITY_COUPLING_UNDETERMINED = 1 << 4   # a z thruster undetermined: its coupling NaN

# records whose share of their frame's change is unknown: no prediction for that frame
FLAGS_NOT_FITTED_PLACEMENT = FLAG_UNKNOWN_THRUSTER | FLAG_ON_TIME_RANGE | FLAG_AXIS_TWICE


@dataclasses.dataclass(frozen=True)
class FitParams:
    """Attributes
    ----------
    min_firings : int
        Fewest firings (on-time > 0) of a thruster in a window for its line; fewer: NaN.
    min_units_spread : int
        The on-times of a thruster must span at least this many units (else gain and zero
        point are not separable).
    max_iterations : int
        Gauss-Newton iterations (the model is bilinear only through the z cross-coupling).
    clip_sigma : float
        An event with a residual beyond this many sigma of the scatter is dropped as an
        outlier (and the fit repeated, up to ``clip_rounds`` times).
    """

    min_firings: int = 6
    min_units_spread: int = 2
    max_iterations: int = 12
    clip_sigma: float = 5.0
    clip_rounds: int = 3


@dataclasses.dataclass(frozen=True)
class ThrusterFit:
    """One window's solution; the contract's ThrusterCalibration fields (torque_nm is filled
    by ``solve_window`` from the inertia) and what the stage needs besides.

    Attributes
    ----------
    n_firings : (6,) int
        Firings with on-time > 0 used per thruster.
    n_zero_length : (6,) int
        Zero-length records in usable frames (changes compared with zero, not in the lines).
    gain_rad_s_per_unit, sigma_gain_rad_s_per_unit : (6,)
    zero_point_units, sigma_zero_point_units : (6,)
    residual_rad_s : (6,)
        Rms residual on the thruster's own axis of the frames it fired in (dof-corrected):
        the noise left after the fit (seed 8.4: 0.01"/s first tank, 0.02"/s second), the
        thruster's own scatter and the measurements' errors together, as the seed's figure.
    own_noise_rad_s : (6,)
        The thruster's own scatter: the residual's variance less the mean measurement
        variance the formal errors of those frames carry (``own_noise``). An upper bound: an
        error of the reconstructed rates' jump at a firing that the rates' local fits cannot
        see (a smooth reconstruction with the jump it was given) stays in it.
    cross_coupling_plus_z, cross_coupling_minus_z : (2,)
        x and y change per unit of |z change|, and their sigma_* (2,).
    determined : (6,) bool
        False: too few firings in the window, every figure of that thruster NaN.
    noise_rad_s : (3,)
        Scatter per axis beyond the measurements' formal errors (the weights' extra term).
    parameters, covariance : (16,), (16, 16)
        alpha, beta, c as in the module docstring; NaN rows/columns for undetermined ones.
    n_events_used : int
    chi2_per_dof : float
        Of the final weighted fit (1 by construction where the noise term is free).
    quality : int
        QUALITY_* bits.
    outliers : (K,) int
        Events dropped as outliers (their residual beyond FitParams.clip_sigma).
    torque_nm, sigma_torque_nm : (6,)
        Filled by ``window.with_torques`` (NaN from the fit alone).
    """

    n_firings: np.ndarray
    n_zero_length: np.ndarray
    gain_rad_s_per_unit: np.ndarray
    sigma_gain_rad_s_per_unit: np.ndarray
    zero_point_units: np.ndarray
    sigma_zero_point_units: np.ndarray
    residual_rad_s: np.ndarray
    cross_coupling_plus_z: np.ndarray
    cross_coupling_minus_z: np.ndarray
    sigma_cross_coupling_plus_z: np.ndarray
    sigma_cross_coupling_minus_z: np.ndarray
    determined: np.ndarray
    noise_rad_s: np.ndarray
    parameters: np.ndarray
    covariance: np.ndarray
    n_events_used: int
    chi2_per_dof: float
    quality: int
    outliers: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    torque_nm: np.ndarray = dataclasses.field(default_factory=lambda: np.full(6, np.nan))
    sigma_torque_nm: np.ndarray = dataclasses.field(default_factory=lambda: np.full(6, np.nan))
    own_noise_rad_s: np.ndarray = dataclasses.field(default_factory=lambda: np.full(6, np.nan))


def own_noise(residuals_rad_s, sigma_rad_s, n_params=2):
    """The scatter of the velocity changes themselves from a line's residuals: the residual
    variance (dof-corrected, ``n_params`` fitted) less the mean variance of the measurements
    (the seed's noise left after the fit, 8.4, is both together); 0 when the measurements
    explain all of it."""
    r = np.asarray(residuals_rad_s, float)
    v = np.asarray(sigma_rad_s, float)**2
    if r.size <= n_params:
        return float("nan")
    return float(np.sqrt(max(0.0, np.sum(r**2) / (r.size - n_params) - np.mean(v))))


def model_and_jacobian(parameters, units):
    """Modelled changes (E, 3) of events with on-times ``units`` (E, 6) and the Jacobian
    (E, 3, 16) by the parameters (module docstring; seed 8.4's linear relation of the
    velocity change to the on-time and an offset, per thruster and sign, with the z
    thrusters' cross-coupling of Fig. 8.10)."""
    p = np.asarray(parameters, dtype=np.float64)
    u = np.asarray(units, dtype=np.float64)
    on = (u > 0).astype(np.float64)
    e = len(u)
    alpha, beta, c = p[:6], p[6:12], p[12:16].reshape(2, 2)
    magnitude = alpha * u - beta * on                      # |dw| on the own axis, (E, 6)
    jac = np.zeros((e, 3, N_PARAMS))
    k = np.arange(N_THRUSTERS)
    jac[:, THRUSTER_AXIS, k] = THRUSTER_SIGN * u
    jac[:, THRUSTER_AXIS, 6 + k] = -THRUSTER_SIGN * on
    # the z thrusters' x, y rows: c (alpha u - beta)
    zk = np.array(Z_THRUSTERS)
    jac[:, 0:2, zk] += c.T[None] * u[:, None, zk]
    jac[:, 0:2, 6 + zk] -= c.T[None] * on[:, None, zk]
    jac[:, 0, 12] = magnitude[:, 4]
    jac[:, 1, 13] = magnitude[:, 4]
    jac[:, 0, 14] = magnitude[:, 5]
    jac[:, 1, 15] = magnitude[:, 5]
    # the model is linear in alpha, beta at fixed c and linear in c: J p = 2 x the c terms
    model = np.einsum("eap,p->ea", jac[:, :, :12], p[:12])
    return model, jac


def _excess_noise(resid2, var, rows, n_params_axis):
    """Per axis the scatter s^2 beyond the formal variances that makes the weighted chi^2
    equal its degrees of freedom (a few fixed-point steps from the moment estimate)."""
    s2 = np.zeros(3)
    for a in range(3):
        r2, v = resid2[rows[:, a], a], var[rows[:, a], a]
        dof = len(r2) - n_params_axis[a]
        if dof <= 0:
            continue
        s = max(0.0, (r2.sum() - v.sum()) / dof)
        for _ in range(20):
            w = 1.0 / (v + s)
            chi2 = np.sum(r2 * w)
            # Newton on chi2(s) = dof
            d = -np.sum(r2 * w**2)
            step = (chi2 - dof) / d
            s_new = max(0.0, s - step)
            if abs(s_new - s) <= 1e-6 * max(s, 1e-30):
                s = s_new
                break
            s = s_new
        s2[a] = s
    return s2


def _normal(jac, w, r):
    """Normal matrix and right-hand side of rows (E, 3) with weights ``w``, residuals ``r``."""
    j2 = jac.reshape(-1, jac.shape[-1])
    wj = j2 * w.reshape(-1, 1)
    return wj.T @ j2, wj.T @ r.reshape(-1)


def usable_events(events: FiringEvents, changes: VelocityChanges) -> np.ndarray:
    """Events that enter the lines: measured, no flag that keeps them out, a firing > 0."""
    return (changes.measured & ((changes.flags & FLAGS_NOT_FITTED) == 0)
            & np.any(events.units > 0, axis=1))


def fit_calibration(events: FiringEvents, changes: VelocityChanges,
                    params: FitParams = FitParams(), select=None) -> ThrusterFit:
    """Least-squares lines of the velocity changes against the recorded on-times (seed 8.4,
    Table 8.3's zero points, Fig. 8.10's cross-coupling): weighted Gauss-Newton over all
    usable events and axes at once (a frame may hold firings of several axes; the z
    thrusters' x, y changes ride on the x, y rows), weights 1 / (sigma_meas^2 + s_a^2) with
    the per-axis scatter s_a found from the residuals, covariance from the normal matrix.

    ``select``: optional (E,) bool of the events of the window. Zero-length firings add
    nothing to their frame's change (module docstring); de-storage events are free changes
    (fitted exactly by their own parameters: they take nothing from any thruster, so they are
    simply left out of the normal equations).
    """
    usable = usable_events(events, changes)
    clean = changes.measured & ((changes.flags & FLAGS_NOT_FITTED) == 0)
    if select is not None:
        usable &= np.asarray(select, dtype=bool)
        clean &= np.asarray(select, dtype=bool)
    u = np.where(usable[:, None], events.units, 0).astype(np.int64)
    on = u > 0
    n_firings = on.sum(axis=0)
    zero_length = clean[:, None] & events.fired & (events.units == 0)
    spread = np.where(n_firings > 0, np.where(on, u, 0).max(axis=0, initial=0)
                      - np.where(on, u, 1 << 30).min(axis=0, initial=1 << 30), 0)
    determined = (n_firings >= params.min_firings) & (spread >= params.min_units_spread)
    quality = 0 if determined.all() else QUALITY_UNDETERMINED
    active = np.concatenate([determined, determined, np.repeat(determined[4:6], 2)])
    if not (determined[4] and determined[5]):
        quality |= QUALITY_COUPLING_UNDETERMINED
    # rows: an axis some firing acts on, none of them undetermined
    acts = np.zeros((len(u), 3), dtype=bool)
    bad = np.zeros((len(u), 3), dtype=bool)
    for k in range(N_THRUSTERS):
        axes = [THRUSTER_AXIS[k]] + ([0, 1] if k in Z_THRUSTERS else [])
        for a in axes:
            acts[:, a] |= on[:, k]
            bad[:, a] |= on[:, k] & ~determined[k]
    rows = acts & ~bad & usable[:, None]
    y = np.where(rows, changes.dw_rad_s, 0.0)
    var = np.where(rows, changes.sigma_rad_s**2, 1.0)
    n_params_axis = np.array([active[[0, 1, 6, 7, 12, 14]].sum(), active[[2, 3, 8, 9, 13, 15]].sum(),
                              active[[4, 5, 10, 11]].sum()])
    idx = np.flatnonzero(active)
    p = np.zeros(N_PARAMS)
    p, s2, converged = _gauss_newton(p, u, y, var, rows, idx, n_params_axis, params.max_iterations)
    # outliers (the reconstructed rates go wrong near some firings): drop the events with a
    # row beyond clip_sigma of the scatter found, refit, until none is left
    outlier = np.zeros(len(u), dtype=bool)
    for _ in range(params.clip_rounds if len(idx) else 0):
        model, _ = model_and_jacobian(p, u)
        z = np.where(rows, (y - model) / np.sqrt(var + s2), 0.0)
        new = np.any(np.abs(z) > params.clip_sigma, axis=1) & ~outlier
        if not new.any():
            break
        outlier |= new
        rows &= ~outlier[:, None]
        p, s2, converged = _gauss_newton(p, u, y, var, rows, idx, n_params_axis,
                                         params.max_iterations, start_linear=False)
    if not converged and len(idx):
        quality |= QUALITY_NOT_CONVERGED
    on &= ~outlier[:, None]
    n_firings = on.sum(axis=0)
    model, jac = model_and_jacobian(p, u)
    r = np.where(rows, y - model, 0.0)
    w = np.where(rows, 1.0 / (var + s2), 0.0)
    if len(idx):
        normal, _ = _normal(jac[:, :, idx], w, r)
    dof = max(int(rows.sum()) - len(idx), 1)
    chi2 = float(np.sum(r**2 * w) / dof)
    cov = np.full((N_PARAMS, N_PARAMS), np.nan)
    if len(idx):
        cov[np.ix_(idx, idx)] = np.linalg.inv(normal)
    p_out = np.where(active, p, np.nan)
    alpha, beta = p_out[:6], p_out[6:12]
    var_a = np.diag(cov)[:6]
    var_b = np.diag(cov)[6:12]
    cov_ab = cov[np.arange(6), 6 + np.arange(6)]
    zp = beta / alpha
    # zero point = beta / alpha, first-order propagation of the (alpha, beta) covariance
    var_zp = (var_b - 2 * zp * cov_ab + zp**2 * var_a) / alpha**2
    residual = np.full(6, np.nan)
    own = np.full(6, np.nan)
    for k in range(N_THRUSTERS):
        sel = on[:, k] & rows[:, THRUSTER_AXIS[k]]
        if determined[k] and sel.sum() > 2:
            residual[k] = np.sqrt(np.sum(r[sel, THRUSTER_AXIS[k]]**2) / (sel.sum() - 2))
            own[k] = own_noise(r[sel, THRUSTER_AXIS[k]], np.sqrt(var[sel, THRUSTER_AXIS[k]]))
    c = p_out[12:16]
    sc = np.sqrt(np.diag(cov)[12:16])
    return ThrusterFit(
        n_firings=n_firings.astype(np.uint32), n_zero_length=zero_length.sum(axis=0).astype(np.uint32),
        gain_rad_s_per_unit=alpha, sigma_gain_rad_s_per_unit=np.sqrt(var_a),
        zero_point_units=zp, sigma_zero_point_units=np.sqrt(var_zp), residual_rad_s=residual,
        cross_coupling_plus_z=c[:2].copy(), cross_coupling_minus_z=c[2:].copy(),
        sigma_cross_coupling_plus_z=sc[:2].copy(), sigma_cross_coupling_minus_z=sc[2:].copy(),
        determined=determined, noise_rad_s=np.sqrt(s2), parameters=p_out, covariance=cov,
        n_events_used=int((usable & ~outlier).sum()), chi2_per_dof=chi2, quality=int(quality),
        outliers=np.flatnonzero(outlier), own_noise_rad_s=own)


def _gauss_newton(p, u, y, var, rows, idx, n_params_axis, max_iterations, start_linear=True):
    """Weighted Gauss-Newton of the model on ``rows`` for the parameters ``idx``, the
    per-axis scatter re-found each step. Returns (parameters, scatter^2 (3,), converged)."""
    p = p.copy()
    s2 = np.zeros(3)
    lines = idx[idx < 12]   # a first step without the couplings (their columns vanish at 0)
    for it in range(max_iterations if len(idx) else 0):
        model, jac = model_and_jacobian(p, u)
        r = np.where(rows, y - model, 0.0)
        if it > 0 or not start_linear:
            s2 = _excess_noise(r**2, var, rows, n_params_axis)
        w = np.where(rows, 1.0 / (var + s2), 0.0)
        if it == 0 and start_linear:
            normal0, grad0 = _normal(jac[:, :, lines], w, r)
            p[lines] += np.linalg.solve(normal0, grad0)
            continue
        normal, grad = _normal(jac[:, :, idx], w, r)
        step = np.linalg.solve(normal, grad)
        p[idx] += step
        # settled: every step well below its own sigma
        if it > 1 and np.all(np.abs(step) <= 1e-6 * np.sqrt(np.diag(np.linalg.inv(normal)))):
            return p, s2, True
    return p, s2, not len(idx)


def predict_changes(fit: ThrusterFit, events: FiringEvents):
    """Velocity change per event (E, 3) predicted by a calibration and its sigma (E, 3): the
    calibration's formal error propagated through the model, and the firing scatter
    (``noise_rad_s``) on every axis of a frame with a firing (the seed's 0.01-0.02"/s left
    after a firing). NaN where a thruster of the event is undetermined, for artificial
    (de-storage) events and events with records that cannot be placed."""
    u = events.units
    p = np.nan_to_num(fit.parameters)
    model, jac = model_and_jacobian(p, u)
    cov = np.nan_to_num(fit.covariance)
    var_cal = np.einsum("eap,pq,eaq->ea", jac, cov, jac)
    fired = np.any(u > 0, axis=1)
    sigma = np.sqrt(var_cal + np.where(fired[:, None], fit.noise_rad_s**2, 0.0))
    bad = np.zeros(model.shape, dtype=bool)
    for k in range(N_THRUSTERS):
        if not fit.determined[k]:
            axes = [THRUSTER_AXIS[k]] + ([0, 1] if k in Z_THRUSTERS else [])
            bad[:, axes] |= (u[:, k] > 0)[:, None]
    bad |= ((events.flags & (FLAG_ARTIFICIAL | FLAGS_NOT_FITTED_PLACEMENT)) != 0)[:, None]
    return np.where(bad, np.nan, model), np.where(bad, np.nan, sigma)



def prediction_residuals(measured, sigma_measured, predicted, sigma_predicted, mask=None):
    """Rms per axis of measured - predicted (rad/s) and of the same normalised by
    sqrt(sigma_measured^2 + sigma_predicted^2) (1 for honest errors), over ``mask``
    (default: every event where both are finite). Returns (rms (3,), normalised rms (3,),
    n (3,))."""
    d = np.asarray(measured) - np.asarray(predicted)
    s = np.sqrt(np.asarray(sigma_measured)**2 + np.asarray(sigma_predicted)**2)
    ok = np.isfinite(d) & np.isfinite(s)
    if mask is not None:
        ok &= np.asarray(mask, bool)[:, None]
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.where(ok, d**2, 0.0).sum(axis=0) / n)
        z = np.sqrt(np.where(ok, (d / s)**2, 0.0).sum(axis=0) / n)
    return rms, z, n
