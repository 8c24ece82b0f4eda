"""Typed blocks: one frozen dataclass of numpy arrays per raw message type of CONTRACT.md, and
per solution type a node consumes. Estimators take and return these, never messages; the one
conversion to and from messages (with validation) is :func:`hipcal_ros.convert.to_block` /
:func:`hipcal_ros.convert.from_block`.

Units and time scales are those of the message fields (SI; ``*_utc_s`` UTC POSIX s,
``obt_ticks`` on-board time counts, ``tt_s`` TT seconds since J2000.0). ``stamp_utc_ns`` is the
header stamp, exact (POSIX ns): for raw blocks the ground receipt time (ordering only, never a
precise time of a sample).
"""
from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, TypeVar

import numpy as np

B = TypeVar("B", bound="Block")


def stamp_ns(utc_s: float) -> int:
    """UTC POSIX s -> the nearest POSIX ns (a block's ``stamp_utc_ns``)."""
    return int(round(utc_s * 1e9))


@dataclasses.dataclass(frozen=True)
class Block:
    """Parallel arrays of equal length (``ARRAYS``) plus scalars."""

    ARRAYS: ClassVar[tuple[str, ...]] = ()
    stamp_utc_ns: int

    @property
    def stamp_utc_s(self) -> float:
        return self.stamp_utc_ns * 1e-9

    def __len__(self) -> int:
        return int(getattr(self, self.ARRAYS[0]).size) if self.ARRAYS else 0

    def select(self: B, index: Any) -> B:
        """The block of the samples picked by ``index`` (a boolean mask, indices or a
        slice); scalars are kept."""
        return dataclasses.replace(self, **{name: getattr(self, name)[index]
                                            for name in self.ARRAYS})


@dataclasses.dataclass(frozen=True)
class TimeTagBlock(Block):
    """Consecutive telemetry formats as tagged on the ground."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("format_counter", "obt_ticks", "gst_utc_s",
                                         "reported_delay_s", "station")
    format_counter: np.ndarray       # uint64, telemetry format number
    obt_ticks: np.ndarray            # uint64, OBT at the start of the format
    gst_utc_s: np.ndarray            # float64, station time tag, UTC POSIX s (delays in it)
    reported_delay_s: np.ndarray     # float64, receiver delay reported by the station, s
    station: np.ndarray              # str, station code


@dataclasses.dataclass(frozen=True)
class EphemerisBlock(Block):
    """Satellite state samples, geocentric J2000 axes."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("utc_s", "x_m", "y_m", "z_m",
                                         "vx_m_s", "vy_m_s", "vz_m_s")
    utc_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    vx_m_s: np.ndarray
    vy_m_s: np.ndarray
    vz_m_s: np.ndarray

    @property
    def position_m(self) -> np.ndarray:
        """(n, 3) positions, m."""
        return np.column_stack([self.x_m, self.y_m, self.z_m])

    @property
    def velocity_m_s(self) -> np.ndarray:
        """(n, 3) velocities, m/s."""
        return np.column_stack([self.vx_m_s, self.vy_m_s, self.vz_m_s])


@dataclasses.dataclass(frozen=True)
class AttitudeBlock(Block):
    """Reconstructed attitude (J2000 -> satellite, scalar last) and inertial rates."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("obt_ticks", "qx", "qy", "qz", "qw",
                                         "wx_rad_s", "wy_rad_s", "wz_rad_s")
    obt_ticks: np.ndarray
    qx: np.ndarray
    qy: np.ndarray
    qz: np.ndarray
    qw: np.ndarray
    wx_rad_s: np.ndarray
    wy_rad_s: np.ndarray
    wz_rad_s: np.ndarray


@dataclasses.dataclass(frozen=True)
class GyroBlock(Block):
    """Readings of one gyro."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("obt_ticks", "counts")
    gyro_id: int
    quantum_rad: float
    integration_s: float
    obt_ticks: np.ndarray            # uint64, start of each reading
    counts: np.ndarray               # int32, counts over the reading

    @property
    def rate_rad_s(self) -> np.ndarray:
        return self.counts * (self.quantum_rad / self.integration_s)


@dataclasses.dataclass(frozen=True)
class ThrusterBlock(Block):
    """Thruster firings as recorded."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("obt_ticks", "thruster", "on_time_units")
    obt_ticks: np.ndarray            # uint64, frame start of the firing
    thruster: np.ndarray             # uint8, 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z
    on_time_units: np.ndarray        # uint16, units of 1/75 s


@dataclasses.dataclass(frozen=True)
class OperationsEvent(Block):
    """One entry of the operations reports (no arrays)."""

    kind: str
    utc_s: float
    gyro_id: int
    detail: str


@dataclasses.dataclass(frozen=True)
class OrbitEvent(Block):
    """An orbit event (apogee, perigee, eclipse entry/exit) from the orbit node."""

    orbit: int
    kind: str
    utc_s: float
    obt_ticks: int
    altitude_m: float
    eclipse_duration_s: float = 0.0
    penumbra_utc_s: float = 0.0       # eclipse edges: penumbra entry / exit
    umbra_utc_s: float = 0.0          # eclipse edges: umbra entry / exit (0: none)
    period_s: float = 0.0             # apogee: the orbit that ended (eq. 8.1's T_orb)
    eclipse_s: float = 0.0            # apogee: its time in eclipse (T_ecl)
    sun_distance_au: float = 0.0      # apogee: d at its middle
    exposure_factor: float = 0.0      # apogee: eq. 8.1
    obt_sigma_s: float = 0.0          # formal error of obt_ticks, s
    obt_quality: int = 0              # how obt_ticks was found (OBT_* bits of orbit_events)
    quality: int = 0                  # QUALITY_CUT_SHORT: published after a stop of the run


#: TimeCorrectionBlock.flags bits (CONTRACT.md, msg_defs/msg/TimeCorrectionBlock.msg): the one
#: place they are defined (the time tagging sets bits 0-2 on /hipcal/time/tagged; the clock
#: re-publishes that stream on /hipcal/time/corrected with its bridged delays, bit 3; the
#: report and monitor read them).
FLAG_BELOW_HORIZON = 1
FLAG_REJECTED_OUTLIER = 2
FLAG_DELAY_UNCALIBRATED = 4
#: delay bridged by the clock from calibrated passes (a clock_bridge of
#: /hipcal/clock/station_delays applied; bit 2 then clear)
FLAG_DELAY_BRIDGED = 8


@dataclasses.dataclass(frozen=True)
class TimeCorrectionBlock(Block):
    """Corrected time of the formats of one time-tag block: as the timetag node tags them
    (/hipcal/time/tagged), or with the clock node's bridged delays applied
    (/hipcal/time/corrected)."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("format_counter", "obt_ticks", "utc_emit_s", "tt_s",
                                         "light_time_s", "delay_correction_s",
                                         "lockin_seconds", "station", "flags",
                                         "delay_sigma_s")
    format_counter: np.ndarray
    obt_ticks: np.ndarray
    utc_emit_s: np.ndarray
    tt_s: np.ndarray
    light_time_s: np.ndarray
    delay_correction_s: np.ndarray
    lockin_seconds: np.ndarray
    station: np.ndarray
    flags: np.ndarray
    #: formal error of delay_correction_s, s (0: a reference station, or not given)
    delay_sigma_s: np.ndarray = dataclasses.field(default_factory=lambda: np.empty(0))
    revision: int = 0                # 0 first publication; n > 0 the n-th revision of these formats
    quality: int = 0                 # QUALITY_CUT_SHORT: published after a stop of the run

    def __post_init__(self) -> None:
        # a block from a bag that lacks the field: every correction taken as exact
        if self.delay_sigma_s.size == 0 and self.format_counter.size:
            object.__setattr__(self, "delay_sigma_s", np.zeros(self.format_counter.size))


@dataclasses.dataclass(frozen=True)
class StationDelayCalibration(Block):
    """Receiver delay correction of a station relative to the reference stations over a
    stretch of its formats: from one hand-over (timetag node, ``METHOD_HANDOVER``) or bridged
    by the clock fit's continuity (clock node, ``METHOD_CLOCK_BRIDGE``)."""

    METHOD_HANDOVER: ClassVar[str] = "handover"
    METHOD_CLOCK_BRIDGE: ClassVar[str] = "clock_bridge"

    reference_station: str
    station: str
    utc_s: float                     # UTC POSIX s of the hand-over (a bridge: valid_from_utc_s)
    relative_delay_s: float          # delay correction to add to the station's reported delay, s
    sigma_s: float                   # formal error, s
    n_samples: int                   # time tags used
    quality: int = 0                 # QUALITY_CUT_SHORT: published after a stop of the run
    method: str = "handover"         # handover | clock_bridge
    valid_from_utc_s: float = 0.0    # emission UTC of the stretch's first format it holds for
    valid_to_utc_s: float = 0.0      # ... and of its last
    orbit: int = 0                   # clock_bridge: the ClockSolution orbit it came from
    revision: int = 0                # clock_bridge: that ClockSolution's revision


@dataclasses.dataclass(frozen=True)
class ClockSolution(Block):
    """One orbit's OBT model from the clock node (CONTRACT.md): offset(obt_s) = tt_emit_s -
    obt_s as ``scipy.interpolate.BSpline(knots_obt_s, coefficients, degree)``; a break is a
    knot of multiplicity degree + 1. Evaluate with :mod:`hipcal_ros.clock_model`."""

    QUALITY_FEW_TAGS: ClassVar[int] = 1
    QUALITY_SINGLE_STATION: ClassVar[int] = 2
    QUALITY_COUNTER_RESET: ClassVar[int] = 4
    QUALITY_OUTLIERS: ClassVar[int] = 8
    QUALITY_NO_DATA: ClassVar[int] = 16

    orbit: int
    obt_start_ticks: int
    obt_end_ticks: int
    model: str
    degree: int
    knots_obt_s: np.ndarray
    coefficients: np.ndarray
    coefficient_sigma_s: np.ndarray
    information_band: np.ndarray     # (degree + 1) x len(coefficients), row-major, s^-2
    mean_rate: float
    min_rate: float
    max_rate: float
    rms_residual_s: float
    n_used: int
    n_rejected: int
    revision: int
    break_obt_s: np.ndarray
    break_size_s: np.ndarray
    quality: int = 0
    covariance_s2: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    mean_rate_sigma: float = 0.0
    break_size_sigma_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


@dataclasses.dataclass(frozen=True)
class GyroCalibration(Block):
    """One gyro over one orbit (eq. 8.2): gyro rate = response . omega + drift (the gyro
    node). Fixed-size arrays as numpy arrays: ``response`` (3), ``covariance`` (16,
    row-major 4x4 of response0..2, drift)."""

    QUALITY_CUT_SHORT: ClassVar[int] = 1
    QUALITY_FEW_READINGS: ClassVar[int] = 2
    QUALITY_EXCLUDED: ClassVar[int] = 4
    QUALITY_NO_DATA: ClassVar[int] = 8
    QUALITY_FAILING: ClassVar[int] = 16

    orbit: int
    gyro_id: int
    response: np.ndarray             # (3,), dimensionless
    drift_rad_s: float
    covariance: np.ndarray           # (16,), units 1 and rad/s
    noise_rad_s: float
    lag1_correlation: float
    n_used: int
    n_rejected: int
    excluded_start_obt_s: np.ndarray
    excluded_end_obt_s: np.ndarray
    revision: int = 0
    quality: int = 0


@dataclasses.dataclass(frozen=True)
class ThrusterCalibration(Block):
    """The six thrusters over a rolling window (Table 8.3; the thruster node). Index =
    thruster 0 +x .. 5 -z; every array fixed-size (6, or 2 for the cross-couplings)."""

    QUALITY_CUT_SHORT: ClassVar[int] = 1
    QUALITY_FEW_FIRINGS: ClassVar[int] = 2
    QUALITY_CUT_POINT: ClassVar[int] = 4
    QUALITY_NO_DATA: ClassVar[int] = 8

    first_orbit: int
    last_orbit: int
    n_firings: np.ndarray
    gain_rad_s_per_unit: np.ndarray
    sigma_gain_rad_s_per_unit: np.ndarray
    zero_point_units: np.ndarray
    sigma_zero_point_units: np.ndarray
    residual_rad_s: np.ndarray
    torque_nm: np.ndarray
    cross_coupling_plus_z: np.ndarray
    cross_coupling_minus_z: np.ndarray
    # the prediction's error (the torque node predicts firings from a window's calibration):
    # covariance of gain and zero point per thruster, and the couplings' formal errors
    cov_gain_zero_point: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6))
    sigma_cross_coupling_plus_z: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(2))
    sigma_cross_coupling_minus_z: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(2))
    revision: int = 0
    quality: int = 0


@dataclasses.dataclass(frozen=True)
class TorqueCalibration(Block):
    """Inertia-tensor ratios and torques over one orbit (eqs. 8.3-8.8, Table 8.4; the torque
    node): ``term``, ``value_rad_s2``, ``sigma_rad_s2`` parallel."""

    QUALITY_CUT_SHORT: ClassVar[int] = 1
    QUALITY_FEW_SAMPLES: ClassVar[int] = 2
    QUALITY_MISSING_INPUT: ClassVar[int] = 4
    QUALITY_NO_DATA: ClassVar[int] = 8
    QUALITY_UNDETERMINED: ClassVar[int] = 16
    QUALITY_SUN_POINTING: ClassVar[int] = 32
    QUALITY_ILL_CONDITIONED: ClassVar[int] = 64
    QUALITY_NAN_RATES: ClassVar[int] = 128

    orbit: int
    term: np.ndarray                 # str, e.g. x:sin1, z:mag
    value_rad_s2: np.ndarray
    sigma_rad_s2: np.ndarray
    inertia_ratio: np.ndarray        # (6,), eq. 8.7's order
    sigma_inertia_ratio: np.ndarray  # (6,)
    magnetic_moment_am2: np.ndarray  # (3,), A m^2
    eclipse_magnetic_moment_z_am2: float
    rms_residual_rad_s2: float
    n_used: int
    sigma_magnetic_moment_am2: np.ndarray = dataclasses.field(
        default_factory=lambda: np.full(3, np.nan))   # (3,), A m^2 (NaN: undetermined)
    sigma_eclipse_magnetic_moment_z_am2: float = float("nan")
    # impulsive hits (seed 8.6) found in the orbit and cut from the fit, as events: UTC s,
    # and per hit the rate jump and its formal error, 3 values each (x, y, z), rad/s
    hit_utc_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    hit_jump_rad_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    sigma_hit_jump_rad_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    revision: int = 0
    quality: int = 0


@dataclasses.dataclass(frozen=True)
class GyroDestorage(Block):
    """One de-storage of a gyro: spin-up, run, spin-down, on OBT (the gyro node)."""

    gyro_id: int
    spin_up_start_obt_ticks: int
    spin_up_end_obt_ticks: int
    spin_down_start_obt_ticks: int
    spin_down_end_obt_ticks: int
    sigma_s: float                   # formal error of each of the four times, s
    revision: int = 0
    quality: int = 0                 # QUALITY_CUT_SHORT: published after a stop of the run


@dataclasses.dataclass(frozen=True)
class RateBlock(Block):
    """Calibrated inertial rates of consecutive frames, satellite axes (the gyro node).
    ``covariance`` is (n, 6): xx, xy, xz, yy, yz, zz per frame, rad^2/s^2 (flat in the
    message)."""

    ARRAYS: ClassVar[tuple[str, ...]] = ("obt_ticks", "wx_rad_s", "wy_rad_s", "wz_rad_s",
                                         "covariance")
    #: values per sample of the arrays that hold several (flat in the message)
    WIDTHS: ClassVar[dict[str, int]] = {"covariance": 6}
    obt_ticks: np.ndarray            # uint64, frame start
    wx_rad_s: np.ndarray
    wy_rad_s: np.ndarray
    wz_rad_s: np.ndarray
    covariance: np.ndarray           # (n, 6), rad^2/s^2
    calibration_orbit: int           # orbit of the gyro calibration applied
    gyro_ids: np.ndarray             # uint8, gyros used (not per frame)
    quality: int = 0                 # QUALITY_CUT_SHORT: published after a stop of the run

    def __post_init__(self) -> None:
        _per_sample(self)


@dataclasses.dataclass(frozen=True)
class FiringBlock(Block):
    """Thruster firings with the measured and predicted velocity change across each (the
    thruster node). ``sigma_dw_rad_s`` is (n, 3): per axis (flat in the message)."""

    FLAG_ARTIFICIAL: ClassVar[int] = 1
    FLAG_UNUSABLE: ClassVar[int] = 2
    ARRAYS: ClassVar[tuple[str, ...]] = ("obt_ticks", "thruster", "on_time_units",
                                         "dwx_rad_s", "dwy_rad_s", "dwz_rad_s",
                                         "sigma_dw_rad_s", "predicted_dwx_rad_s",
                                         "predicted_dwy_rad_s", "predicted_dwz_rad_s",
                                         "sigma_predicted_dw_rad_s", "flags")
    WIDTHS: ClassVar[dict[str, int]] = {"sigma_dw_rad_s": 3, "sigma_predicted_dw_rad_s": 3}
    obt_ticks: np.ndarray            # uint64, frame start of the firing
    thruster: np.ndarray             # uint8, 0 +x .. 5 -z
    on_time_units: np.ndarray        # uint16, units of 1/75 s
    dwx_rad_s: np.ndarray
    dwy_rad_s: np.ndarray
    dwz_rad_s: np.ndarray
    sigma_dw_rad_s: np.ndarray       # (n, 3), rad/s
    predicted_dwx_rad_s: np.ndarray
    predicted_dwy_rad_s: np.ndarray
    predicted_dwz_rad_s: np.ndarray
    sigma_predicted_dw_rad_s: np.ndarray   # (n, 3), rad/s: formal error of the prediction
    flags: np.ndarray                # uint8, FLAG_* bits
    obt_end_ticks: int = 0           # every firing before this OBT not in an earlier block
    quality: int = 0                 # QUALITY_CUT_SHORT: published after a stop of the run

    def __post_init__(self) -> None:
        _per_sample(self)


def _per_sample(block: Block) -> None:
    """Arrays of several values per sample as (n, width), whether given flat (from a
    message) or already shaped."""
    widths: dict[str, int] = getattr(block, "WIDTHS", {})
    for name, width in widths.items():
        value = np.asarray(getattr(block, name))
        if value.ndim == 1 and value.size % width == 0:
            object.__setattr__(block, name, value.reshape(-1, width))


#: message type name (``pkg/msg/Type``) -> block class
BY_TYPE: dict[str, type[Block]] = {
    f"hipcal_msgs/msg/{cls.__name__}": cls
    for cls in (TimeTagBlock, EphemerisBlock, AttitudeBlock, GyroBlock, ThrusterBlock,
                OperationsEvent, OrbitEvent, TimeCorrectionBlock,
                StationDelayCalibration, ClockSolution, GyroCalibration, ThrusterCalibration,
                TorqueCalibration, GyroDestorage, RateBlock, FiringBlock)
}
