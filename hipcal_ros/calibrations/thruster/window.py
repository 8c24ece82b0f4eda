"""One rolling window of the thruster calibration from the raw arrays (seed 8.4: "calibrated by
means of on average two days of data"): checks, out-of-margin stretches, events, velocity
changes, the lines, torques; and the per-firing table of the FiringBlock exchange."""
from __future__ import annotations

import dataclasses

import numpy as np

from ...mission.constants import FRAME_TICKS
from .geometry import thruster_torques_nm
from .inputs import (
    FLAG_ARTIFICIAL,
    FLAG_REASONS,
    FLAG_UNUSABLE,
    FiringEvents,
    check_firings,
    group_events,
    in_intervals,
)
from .measure import MeasureParams, VelocityChanges, measure_velocity_changes
from .model import (
    QUALITY_UNUSABLE_EXCLUDED,
    FitParams,
    ThrusterFit,
    fit_calibration,
    predict_changes,
)
from .recovery import out_of_margin_stretches

#: a-priori inertia tensor, kg m^2 (DESIGN.md: Ixx 534, Iyy 590, Izz 495, off-diagonals ~1/100)
DEFAULT_INERTIA_KG_M2 = ((534.0, -5.3, 4.6), (-5.3, 590.0, 5.9), (4.6, 5.9, 495.0))


@dataclasses.dataclass(frozen=True)
class WindowParams:
    measure: MeasureParams = MeasureParams()
    fit: FitParams = FitParams()
    inertia_kg_m2: tuple = DEFAULT_INERTIA_KG_M2
    max_units: int = 200
    recovery_max_units: int = 8
    recovery_min_run: int = 8


@dataclasses.dataclass(frozen=True)
class WindowResult:
    """Attributes
    ----------
    fit : ThrusterFit
        With torque_nm filled.
    events : FiringEvents
    changes : VelocityChanges
    firing_flags : (M,) uint16
        Per input firing record: its own checks | its event's flags.
    unusable : (K, 2) int64
        Out-of-margin stretches found, [start, end) OBT ticks.
    rejections : dict
        reason -> count of firing records (FLAG_REASONS), for ``reject``.
    """

    fit: ThrusterFit
    events: FiringEvents
    changes: VelocityChanges
    firing_flags: np.ndarray
    unusable: np.ndarray
    rejections: dict


def prepare_events(rate_obt_ticks, rates_rad_s, firing_obt_ticks, thruster, on_time_units,
                   destorage_spins=np.zeros((0, 2)), excluded=np.zeros((0, 2)),
                   params: WindowParams = WindowParams()):
    """Checks, unusable stretches, events and their measured changes: the part done once per
    firing (the stage keeps the result and re-fits it per window). Returns (events, changes,
    firing_flags, unusable, rejections)."""
    ticks = np.asarray(rate_obt_ticks, dtype=np.int64)
    phase = int((ticks[0] - FRAME_TICKS // 2) % FRAME_TICKS) if len(ticks) else 0
    spins = np.asarray(destorage_spins, dtype=np.int64).reshape(-1, 2)
    flags = check_firings(firing_obt_ticks, thruster, on_time_units, frame_phase_ticks=phase,
                          max_units=params.max_units, destorage_spins=spins)
    unusable = out_of_margin_stretches(firing_obt_ticks, thruster, on_time_units,
                                       max_units=params.recovery_max_units,
                                       min_run=params.recovery_min_run)
    flags |= np.where(in_intervals(firing_obt_ticks, unusable), FLAG_UNUSABLE, 0).astype(np.uint16)
    events = group_events(firing_obt_ticks, thruster, on_time_units, flags, spins)
    exc = np.vstack([spins, unusable, np.asarray(excluded, np.int64).reshape(-1, 2)])
    changes = measure_velocity_changes(ticks, rates_rad_s, events, exc, params.measure)
    firing_flags = flags | changes.flags[events.firing_event] if len(flags) else flags
    firing_flags = firing_flags.astype(np.uint16)
    # one reason per record: an unusable stretch's firings have no rates around them either
    counted = np.where(firing_flags & FLAG_UNUSABLE, FLAG_UNUSABLE, firing_flags)
    rejections = {reason: int(np.count_nonzero(counted & bit))
                  for bit, reason in FLAG_REASONS.items() if np.any(counted & bit)}
    return events, changes, firing_flags, unusable, rejections


def with_torques(fit: ThrusterFit, inertia_kg_m2) -> ThrusterFit:
    """The fit with torque_nm (and its sigma) from the gains and the a-priori inertia."""
    torque, _, sigma = thruster_torques_nm(
        fit.gain_rad_s_per_unit, np.nan_to_num(fit.cross_coupling_plus_z),
        np.nan_to_num(fit.cross_coupling_minus_z), inertia_kg_m2, fit.sigma_gain_rad_s_per_unit)
    return dataclasses.replace(fit, torque_nm=torque, sigma_torque_nm=sigma)


def fit_window(events: FiringEvents, changes: VelocityChanges, unusable, start_ticks: int,
               end_ticks: int, params: WindowParams = WindowParams()) -> ThrusterFit:
    """The calibration of the window [start_ticks, end_ticks) from events measured once
    (``prepare_events`` over the data so far): what a rolling window stepped per orbit calls
    (seed 8.4: on average two days of data), with torques and the unusable-stretch bit."""
    select = (events.start_ticks >= start_ticks) & (events.start_ticks < end_ticks)
    fit = with_torques(fit_calibration(events, changes, params.fit, select=select),
                       params.inertia_kg_m2)
    iv = np.asarray(unusable, dtype=np.int64).reshape(-1, 2)
    if np.any((iv[:, 1] > start_ticks) & (iv[:, 0] < end_ticks)):
        fit = dataclasses.replace(fit, quality=fit.quality | QUALITY_UNUSABLE_EXCLUDED)
    return fit


def solve_window(rate_obt_ticks, rates_rad_s, firing_obt_ticks, thruster, on_time_units,
                 destorage_spins=np.zeros((0, 2)), excluded=np.zeros((0, 2)),
                 params: WindowParams = WindowParams()) -> WindowResult:
    """The calibration of one window (≈ 2 days) from its rates and firing records.

    Parameters
    ----------
    rate_obt_ticks : (N,) int
        AttitudeBlock obt_ticks (frame middles), increasing.
    rates_rad_s : (N, 3)
        AttitudeBlock wx, wy, wz.
    firing_obt_ticks, thruster, on_time_units : (M,)
        ThrusterBlock fields.
    destorage_spins : (K, 2) int
        [start, end) of the de-storage spin-ups and spin-downs (``inputs.destorage_spins``
        from GyroDestorage's four times).
    excluded : (J, 2) int
        Further stretches the rate fits must not use.
    """
    events, changes, firing_flags, unusable, rejections = prepare_events(
        rate_obt_ticks, rates_rad_s, firing_obt_ticks, thruster, on_time_units,
        destorage_spins, excluded, params)
    fit = fit_window(events, changes, unusable, np.iinfo(np.int64).min, np.iinfo(np.int64).max,
                     params)
    return WindowResult(fit, events, changes, firing_flags, unusable, rejections)


@dataclasses.dataclass(frozen=True)
class FiringTable:
    """Per firing record, the FiringBlock fields (CONTRACT.md) besides obt_ticks, thruster,
    on_time_units: the measured change across its frame (shared by the firings of one frame;
    artificial de-storage records appended with thruster 255), its sigma, the change the
    calibration predicts for the frame, and the contract's flags (bit 0 artificial, bit 1
    unusable stretch)."""

    obt_ticks: np.ndarray
    thruster: np.ndarray
    on_time_units: np.ndarray
    dw_rad_s: np.ndarray          # (M, 3)
    sigma_dw_rad_s: np.ndarray    # (M, 3)
    predicted_dw_rad_s: np.ndarray
    sigma_predicted_dw_rad_s: np.ndarray
    flags: np.ndarray             # uint8, contract bits
    detail_flags: np.ndarray      # uint16, inputs.FLAG_* bits


ARTIFICIAL_THRUSTER = 255


def firing_table(firing_obt_ticks, thruster, on_time_units, firing_flags, events: FiringEvents,
                 changes: VelocityChanges, fit: ThrusterFit) -> FiringTable:
    """The FiringBlock exchange: measured and predicted change per record (seed 8.4: the
    relation of velocity changes to firing lengths gave the attitude reconstruction
    "boundary conditions ... that allowed for attitude modelling across thruster firings")."""
    predicted, sigma_pred = predict_changes(fit, events)
    ev = events.firing_event
    art = np.flatnonzero(events.artificial)
    idx = np.concatenate([ev, art])
    detail = np.concatenate([np.asarray(firing_flags, np.uint16),
                             events.flags[art] | changes.flags[art]]).astype(np.uint16)
    contract = (((detail & FLAG_ARTIFICIAL) != 0).astype(np.uint8)
                | (((detail & FLAG_UNUSABLE) != 0).astype(np.uint8) << 1))
    order = np.argsort(np.concatenate([np.asarray(firing_obt_ticks, np.int64),
                                       events.start_ticks[art]]), kind="stable")
    return FiringTable(
        obt_ticks=np.concatenate([np.asarray(firing_obt_ticks, np.int64), events.start_ticks[art]])[order],
        thruster=np.concatenate([np.asarray(thruster, np.int64),
                                 np.full(len(art), ARTIFICIAL_THRUSTER)])[order],
        on_time_units=np.concatenate([np.asarray(on_time_units, np.int64),
                                      np.zeros(len(art), np.int64)])[order],
        dw_rad_s=changes.dw_rad_s[idx][order], sigma_dw_rad_s=changes.sigma_rad_s[idx][order],
        predicted_dw_rad_s=predicted[idx][order], sigma_predicted_dw_rad_s=sigma_pred[idx][order],
        flags=contract[order], detail_flags=detail[order])
