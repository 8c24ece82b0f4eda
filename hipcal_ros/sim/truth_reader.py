"""``load_truth(dir)``: a simulated mission's truth in the estimators' terms (issue 9, "Truth in
the estimators' terms"). Names and units follow the solution messages of CONTRACT.md, so a test
or a report compares a solution with its truth field by field. Only tests, benchmarks and
reports read it; the pipeline never does.

Times: UTC POSIX s (``*_utc_s``), OBT s (``*_obt_s`` = ticks / 230400) or ticks, TT seconds
since J2000 (``tt_*``). Rates and accelerations in rad/s and rad/s^2.
"""
from __future__ import annotations

import csv
import glob
import pathlib
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..mission.constants import OBT_TICK_HZ


def _rows(path: pathlib.Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _col(rows, name, dtype=float):
    return np.array([r[name] for r in rows], dtype=dtype) if rows else np.zeros(0, dtype)


@dataclass(frozen=True)
class ClockTruth:
    """ClockSolution's terms: offset(obt_s) = tt_emit_s - obt_s.

    ``obt_s``, ``tt_minus_obt_s``, ``utc_s``, ``utc_minus_obt_s``, ``rate`` (d(OBT - UTC)/dt,
    dimensionless): dense samples (10 s; empty when the run kept no truth series).
    ``break_obt_s``, ``break_size_s`` (offset just after - just before, s), ``break_utc_s``,
    ``break_duration_s``, ``break_kind``: the discontinuities (heater anomalies) no spline
    may cross. ``leap_second_utc_s``: leap seconds inside the run (steps of UTC - OBT only).
    """
    obt_s: np.ndarray
    tt_minus_obt_s: np.ndarray
    utc_s: np.ndarray
    utc_minus_obt_s: np.ndarray
    rate: np.ndarray
    break_obt_s: np.ndarray
    break_size_s: np.ndarray
    break_utc_s: np.ndarray
    break_duration_s: np.ndarray
    break_kind: tuple
    leap_second_utc_s: np.ndarray

    def offset_at(self, obt_s):
        """TT - OBT at OBT instants, interpolated linearly in the 10 s samples, s."""
        return np.interp(obt_s, self.obt_s, self.tt_minus_obt_s)


@dataclass(frozen=True)
class TagSegment:
    """A stretch of consecutive tagged formats with one station, one true delay correction
    (TimeCorrectionBlock.delay_correction_s: to add on top of the reported delay) and one
    lock-in error (lockin_seconds: whole seconds in the tag)."""
    station: str
    first_format: int
    last_format: int
    delay_correction_s: float
    lockin_seconds: int
    start_utc_emit_s: float
    end_utc_emit_s: float


@dataclass(frozen=True)
class TimeTaggingTruth:
    """TimeCorrectionBlock's and StationDelayCalibration's terms.

    ``segments``: every stretch (see TagSegment); ``lockins``: those with a lock-in error,
    from the (re)lock that caused it to the re-lock that ended it. Per format (empty without
    truth series): ``format_counter``, ``utc_emit_s``, ``light_time_s``,
    ``delay_correction_s``, ``lockin_seconds``, ``tagged``. ``passes``: station passes as
    rows (station, pass, start/end UTC, ...).
    """
    segments: tuple
    lockins: tuple
    format_counter: np.ndarray
    utc_emit_s: np.ndarray
    light_time_s: np.ndarray
    delay_correction_s: np.ndarray
    lockin_seconds: np.ndarray
    tagged: np.ndarray
    passes: tuple

    def relative_delay_s(self, station: str, reference_station: str, utc_s: float) -> float:
        """StationDelayCalibration.relative_delay_s: true correction of ``station`` minus that
        of ``reference_station``, each the one in force at (or last before) ``utc_s``."""
        def at(code):
            segs = [s for s in self.segments if s.station == code and s.start_utc_emit_s <= utc_s]
            if not segs:
                segs = [s for s in self.segments if s.station == code]
                if not segs:
                    raise KeyError(f"station {code} never tagged in this run")
                return segs[0].delay_correction_s
            return segs[-1].delay_correction_s
        return at(station) - at(reference_station)


@dataclass(frozen=True)
class OrbitEventsTruth:
    """OrbitEvent's terms, one entry per event in time order: ``orbit`` (apogee-to-apogee
    number; an apogee opens its orbit), ``kind`` (apogee|perigee|eclipse_entry|eclipse_exit),
    ``utc_s``, ``obt_ticks``. ``orbits``: the per-orbit table (orbits.csv) as arrays."""
    orbit: np.ndarray
    kind: tuple
    utc_s: np.ndarray
    obt_ticks: np.ndarray
    orbits: dict


@dataclass(frozen=True)
class GyroTruth:
    """GyroCalibration's terms per orbit for one gyro: ``orbit``, ``response`` (n, 3) (gyro
    rate = response . w + drift), ``drift_rad_s`` (orbit mean), ``noise_rad_s`` and
    ``lag1_correlation`` (effective: readout + reset + quantisation, at the nominal noise
    level), ``active_fraction`` (share of the orbit in operational use),
    ``nominal_noise_fraction`` (share outside bursts and failures). ``bursts``: (start, end)
    UTC of noise bursts."""
    gyro_id: int
    orbit: np.ndarray
    response: np.ndarray
    drift_rad_s: np.ndarray
    noise_rad_s: np.ndarray
    lag1_correlation: np.ndarray
    active_fraction: np.ndarray
    nominal_noise_fraction: np.ndarray
    bursts: tuple


def _firings(root) -> dict:
    """The truth's firings (firings.csv) as ThrusterTruth's firing_* arrays (none: empty)."""
    rows = _rows(root / "firings.csv")
    if not rows:
        return {}
    return {"firing_obt_ticks": _col(rows, "frame_obt_ticks", np.int64),
            "firing_thruster": _col(rows, "thruster", np.int64),
            "firing_dw_rad_s": np.column_stack([_col(rows, k) for k in
                                                ("dwx_rad_s", "dwy_rad_s", "dwz_rad_s")])}


@dataclass(frozen=True)
class ThrusterTruth:
    """ThrusterCalibration's terms per mission day: ``mission_day`` (n,), ``gain_rad_s_per_unit``,
    ``zero_point_units``, ``torque_nm``, (n, 6) in thruster order +x -x +y -y +z -z;
    ``noise_rad_s`` (n,) the firing noise per axis; ``cross_coupling_plus_z`` and
    ``cross_coupling_minus_z`` (2,) as in Figure 8.10; ``tank_change_day``; per simulated
    firing ``firing_obt_ticks`` (its frame's start), ``firing_thruster``, ``firing_dw_rad_s``
    (m, 3) its true velocity change (firings.csv)."""
    mission_day: np.ndarray
    gain_rad_s_per_unit: np.ndarray
    zero_point_units: np.ndarray
    torque_nm: np.ndarray
    noise_rad_s: np.ndarray
    cross_coupling_plus_z: np.ndarray
    cross_coupling_minus_z: np.ndarray
    tank_change_day: float
    firing_obt_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    firing_thruster: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    firing_dw_rad_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def on_day(self, day: float) -> dict:
        """The row of the mission day holding ``day`` (fractional days allowed)."""
        k = int(np.clip(np.searchsorted(self.mission_day, np.floor(day)), 0, len(self.mission_day) - 1))
        return {"gain_rad_s_per_unit": self.gain_rad_s_per_unit[k],
                "zero_point_units": self.zero_point_units[k], "torque_nm": self.torque_nm[k]}


@dataclass(frozen=True)
class TorqueTruth:
    """TorqueCalibration's terms: ``orbit`` (n,), ``term`` (m,) names as the message's
    (``x:sin1`` ... ``z:sin12``, the z ``cos1/sin1/cos2/sin2`` extras, ``x:const`` ...
    with the running gyros' -w x h in the constants), ``value_rad_s2`` (n, m), solar terms
    normalised to 1 AU; ``inertia_ratio`` (6,) in eq. 8.7's order; ``magnetic_moment_am2``
    (3,); ``eclipse_magnetic_moment_z_am2``; ``inertia_kg_m2`` (3, 3)."""
    orbit: np.ndarray
    term: tuple
    value_rad_s2: np.ndarray
    inertia_ratio: np.ndarray
    magnetic_moment_am2: np.ndarray
    eclipse_magnetic_moment_z_am2: float
    inertia_kg_m2: np.ndarray

    def value(self, orbit: int, term: str) -> float:
        return float(self.value_rad_s2[list(self.orbit).index(orbit), self.term.index(term)])


@dataclass(frozen=True)
class HitsTruth:
    """The impulsive hits (seed 8.6) the simulator applied (hits.csv): ``utc_s`` (m,) the frame
    start at which the true rates stepped, ``frame_obt_ticks`` (m,), ``jump_rad_s`` (m, 3) the
    step of the body rates, ``kind`` (forced | major | minor). Empty when none."""
    utc_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frame_obt_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    jump_rad_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    kind: tuple = ()


def _hits(root) -> HitsTruth:
    rows = _rows(root / "hits.csv")
    if not rows:
        return HitsTruth()
    return HitsTruth(utc_s=_col(rows, "utc_s"), frame_obt_ticks=_col(rows, "frame_obt_ticks", np.int64),
                     jump_rad_s=np.column_stack([_col(rows, k) for k in
                                                 ("dwx_rad_s", "dwy_rad_s", "dwz_rad_s")]),
                     kind=tuple(r["kind"] for r in rows))


@dataclass(frozen=True)
class Truth:
    """Everything :func:`load_truth` returns."""
    directory: pathlib.Path
    seed: int
    start: str
    days: float
    scenario: dict
    clock: ClockTruth
    time_tagging: TimeTaggingTruth
    orbit_events: OrbitEventsTruth
    gyros: dict = field(default_factory=dict)      # gyro_id -> GyroTruth
    thrusters: ThrusterTruth | None = None
    torques: TorqueTruth | None = None
    hits: HitsTruth = field(default_factory=HitsTruth)


def _series(root: pathlib.Path, names):
    files = sorted(glob.glob(str(root / "series" / "*.npz")))
    if not files:
        return {n: np.zeros(0) for n in names}
    out: dict[str, list[np.ndarray]] = {n: [] for n in names}
    for f in files:
        with np.load(f) as d:
            for n in names:
                out[n].append(d[n] if n in d.files else np.zeros(0))
    return {n: np.concatenate(v) for n, v in out.items()}


def load_truth(directory) -> Truth:
    """Read DIR (a ``hipcal simulate`` output directory or its ``truth/``) into :class:`Truth`.

    Parameters
    ----------
    directory : path-like
        ``OUT`` or ``OUT/truth`` of ``hipcal simulate --out OUT``.

    Returns
    -------
    Truth
        ``clock``, ``time_tagging``, ``orbit_events``, ``gyros`` (by id), ``thrusters``,
        ``torques``, ``hits``: see each class.
    """
    root = pathlib.Path(directory)
    if (root / "truth" / "scenario.yaml").exists():
        root = root / "truth"
    meta = yaml.safe_load((root / "scenario.yaml").read_text())
    constants = yaml.safe_load((root / "constants.yaml").read_text())
    scenario = meta["scenario"]

    s = _series(root, ["clock_utc_s", "clock_utc_minus_obt_s", "clock_tt_minus_obt_s",
                       "clock_rate", "format_counter", "format_utc_emit_s", "format_tagged",
                       "tag_light_time_s", "tag_delay_correction_s", "tag_lockin_s"])
    breaks = _rows(root / "clock_breaks.csv")
    from ..mission.timescales import LEAP_SECOND_UTC_S, utc_s_from_iso
    t0 = utc_s_from_iso(str(meta["start"]))
    t1 = t0 + float(meta["days"]) * 86400.0
    leaps = LEAP_SECOND_UTC_S[(LEAP_SECOND_UTC_S > t0) & (LEAP_SECOND_UTC_S <= t1)]
    clock = ClockTruth(
        obt_s=s["clock_utc_s"] - s["clock_utc_minus_obt_s"],
        tt_minus_obt_s=s["clock_tt_minus_obt_s"], utc_s=s["clock_utc_s"],
        utc_minus_obt_s=s["clock_utc_minus_obt_s"], rate=s["clock_rate"],
        break_obt_s=_col(breaks, "obt_s"), break_size_s=_col(breaks, "size_s"),
        break_utc_s=_col(breaks, "utc_s"), break_duration_s=_col(breaks, "duration_s"),
        break_kind=tuple(r["kind"] for r in breaks), leap_second_utc_s=leaps)

    segments = tuple(TagSegment(r["station"], int(r["first_format"]), int(r["last_format"]),
                                float(r["delay_correction_s"]), int(r["lockin_s"]),
                                float(r["start_utc_emit_s"]), float(r["end_utc_emit_s"]))
                     for r in _rows(root / "tag_segments.csv"))
    tagged = s["format_tagged"].astype(bool)

    def per_format(values):
        out = np.zeros(len(tagged), dtype=values.dtype if values.size else float)
        if values.size:
            out[tagged] = values
        return out
    time_tagging = TimeTaggingTruth(
        segments=segments, lockins=_merge_lockins(segments),
        format_counter=s["format_counter"].astype(np.int64), utc_emit_s=s["format_utc_emit_s"],
        light_time_s=per_format(s["tag_light_time_s"]),
        delay_correction_s=per_format(s["tag_delay_correction_s"]),
        lockin_seconds=per_format(s["tag_lockin_s"].astype(np.int64)), tagged=tagged,
        passes=tuple(_rows(root / "passes.csv")))

    ev = _rows(root / "orbit_events.csv")
    orbits_rows = _rows(root / "orbits.csv")
    orbit_events = OrbitEventsTruth(
        orbit=_col(ev, "orbit", np.int64), kind=tuple(r["kind"] for r in ev),
        utc_s=_col(ev, "utc_s"), obt_ticks=_col(ev, "obt_ticks", np.int64),
        orbits={k: _col(orbits_rows, k, np.int64 if k == "orbit" else float)
                for k in (orbits_rows[0] if orbits_rows else {})
                if k != "perigee_utc_s"})

    gyros = {}
    g = _rows(root / "gyro_orbits.csv")
    bursts = [r for r in _rows(root / "events.csv") if r["kind"] == "noise_burst"]
    for gid in sorted({int(r["gyro_id"]) for r in g}):
        rows = [r for r in g if int(r["gyro_id"]) == gid]
        gyros[gid] = GyroTruth(
            gyro_id=gid, orbit=_col(rows, "orbit", np.int64),
            response=np.stack([_col(rows, f"response_{a}") for a in "xyz"], 1),
            drift_rad_s=_col(rows, "drift_rad_s"), noise_rad_s=_col(rows, "noise_rad_s"),
            lag1_correlation=_col(rows, "lag1_correlation"),
            active_fraction=_col(rows, "active_fraction"),
            nominal_noise_fraction=_col(rows, "nominal_noise_fraction"),
            bursts=tuple((float(r["utc_s"]), float(r["detail"].split()[-1]))
                         for r in bursts if int(r["gyro_id"]) == gid))

    thrusters = None
    t = _rows(root / "thrusters_daily.csv")
    if t:
        days = np.unique(_col(t, "mission_day", np.int64))

        def grid(name):
            return _col(t, name).reshape(len(days), 6)
        thrusters = ThrusterTruth(
            mission_day=days, gain_rad_s_per_unit=grid("gain_rad_s_per_unit"),
            zero_point_units=grid("zero_point_units"), torque_nm=grid("torque_nm"),
            noise_rad_s=grid("noise_rad_s")[:, 0],
            cross_coupling_plus_z=np.array(constants["cross_coupling_plus_z"]),
            cross_coupling_minus_z=np.array(constants["cross_coupling_minus_z"]),
            tank_change_day=float(scenario["thrusters"]["tank_change_day"]),
            **_firings(root))

    torques = None
    q = _rows(root / "torque_orbits.csv")
    if q:
        orbits = np.unique(_col(q, "orbit", np.int64))
        terms = tuple(dict.fromkeys(r["term"] for r in q))
        values = np.full((len(orbits), len(terms)), np.nan)
        index = {o: k for k, o in enumerate(orbits)}
        for r in q:
            values[index[int(r["orbit"])], terms.index(r["term"])] = float(r["value_rad_s2"])
        torques = TorqueTruth(
            orbit=orbits, term=terms, value_rad_s2=values,
            inertia_ratio=np.array(constants["inertia_ratio"]),
            magnetic_moment_am2=np.array(constants["magnetic_moment_am2"], float),
            eclipse_magnetic_moment_z_am2=float(constants["eclipse_magnetic_moment_z_am2"]),
            inertia_kg_m2=np.array(constants["inertia_kg_m2"]))

    return Truth(directory=root, seed=int(meta["seed"]), start=str(meta["start"]),
                 days=float(meta["days"]), scenario=scenario, clock=clock,
                 time_tagging=time_tagging, orbit_events=orbit_events, gyros=gyros,
                 thrusters=thrusters, torques=torques, hits=_hits(root))


def _merge_lockins(segments) -> tuple:
    """Lock-in stretches: consecutive segments of one station with the same non-zero lock-in
    (a delay change inside a stretch does not end it)."""
    out: list = []
    for seg in segments:
        if seg.lockin_seconds == 0:
            continue
        last = out[-1] if out else None
        if (last is not None and last.station == seg.station
                and last.lockin_seconds == seg.lockin_seconds
                and seg.first_format == last.last_format + 1):
            out[-1] = TagSegment(last.station, last.first_format, seg.last_format,
                                 last.delay_correction_s, last.lockin_seconds,
                                 last.start_utc_emit_s, seg.end_utc_emit_s)
        else:
            out.append(seg)
    return tuple(out)


def obt_s_of_ticks(ticks):
    """CONTRACT.md: obt_s = obt_ticks / 230400."""
    return np.asarray(ticks, dtype=float) / OBT_TICK_HZ
