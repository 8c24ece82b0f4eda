"""The per-format corrected-time product (issue 26), numpy only (no rclpy): every telemetry
format once, with its emission UTC, its formal error and where its station delay came from,
from the solutions of a run (``/hipcal/time/corrected``, ``/hipcal/clock/station_delays``,
``/hipcal/clock/solution``), and ``hipcal export-times`` writing it to CSV (or Parquet, when
pyarrow is installed). The clock stage makes ``/hipcal/time/corrected`` from the time
tagging's ``/hipcal/time/tagged`` with :func:`apply_bridges`, the rule this module applies
to the bags of before it did (and to a run of the time tagging alone).

The delay source of a format (latest revision of it):

* ``reference``: a reference station (its delay taken as correct, applied correction 0;
  ``delay_sigma_s`` its a-priori error, issue 23.4);
* ``handover``: calibrated by the time tagging's hand-overs (directly or through the
  network of hand-overs);
* ``clock_bridge``: not calibrated by a hand-over, but covered by a bridged delay of the
  clock node (the latest revision of its orbit's bridges): applied by the clock stage (flag
  bit 3, ``FLAG_DELAY_BRIDGED``, in /hipcal/time/corrected), or here, from
  /hipcal/clock/station_delays, in a bag whose corrected stream does not carry them;
* ``none``: neither; the station's reported delay (and the last correction known) stand.
"""
from __future__ import annotations

import csv
import dataclasses
import pathlib
from typing import Any, Iterable

import numpy as np

from .blocks import (
    FLAG_DELAY_BRIDGED,
    FLAG_DELAY_UNCALIBRATED,
    StationDelayCalibration,
    TimeCorrectionBlock,
)

SOURCES = ("reference", "handover", "clock_bridge", "none")
#: the timetag node's default reference_stations (a reference's delay_sigma_s is its a-priori
#: error, not 0, so the station tells a reference from a hand-over)
REFERENCE_STATIONS = ("ODW", "PER")
#: a bridge's validity is the emission UTC of its first and last format as the clock saw
#: them; a later revision of those formats' applied correction moves them by ms at most
VALIDITY_SLACK_S = 0.5

COLUMNS = ("format_counter", "obt_ticks", "station", "delay_source", "delay_correction_s",
           "delay_sigma_s", "utc_emit_s", "utc_clock_s", "utc_clock_sigma_s", "clock_orbit")


def latest_formats(blocks: Iterable[TimeCorrectionBlock]) -> dict[str, np.ndarray]:
    """Every format once, from its latest revision (the later published among equal
    revisions), sorted by format counter."""
    blocks = [b for b in blocks if len(b)]
    names = ("format_counter", "obt_ticks", "utc_emit_s", "delay_correction_s",
             "delay_sigma_s", "station", "flags")
    if not blocks:
        return {n: np.zeros(0) for n in names}
    cat = {n: np.concatenate([np.asarray(getattr(b, n)) for b in blocks]) for n in names}
    rev = np.concatenate([np.full(len(b), b.revision) for b in blocks])
    order = np.lexsort((np.arange(rev.size), rev, cat["format_counter"]))
    fc = cat["format_counter"][order]
    last = np.r_[fc[1:] != fc[:-1], True]
    return {n: v[order][last] for n, v in cat.items()}


def latest_bridges(bridges: Iterable[StationDelayCalibration]) -> list[StationDelayCalibration]:
    """The bridges in force: per orbit, those of its latest revision (a ClockSolution
    revision re-publishes the orbit's whole set), in time order."""
    by_orbit: dict[int, tuple[int, list]] = {}
    for b in bridges:
        if b.method != StationDelayCalibration.METHOD_CLOCK_BRIDGE:
            continue
        rev, items = by_orbit.get(b.orbit, (-1, []))
        if b.revision > rev:
            by_orbit[b.orbit] = (b.revision, [b])
        elif b.revision == rev:
            items.append(b)
    out = [b for _, items in by_orbit.values() for b in items]
    return sorted(out, key=lambda b: (b.valid_from_utc_s, b.station))


def bridge_matches(formats: dict[str, np.ndarray], bridges: list[StationDelayCalibration]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which formats a bridge of ``bridges`` (:func:`latest_bridges`: sorted by validity)
    covers: those whose delay is uncalibrated (flag bit 2) inside a bridge's validity (its
    station, emission UTC within ``VALIDITY_SLACK_S``). Returns (their indices, the bridge's
    delay correction for each, its formal error), s. The one rule the clock stage's
    /hipcal/time/corrected (:func:`apply_bridges`) and :func:`delay_sources` share."""
    station = formats["station"].astype(str)
    unc = (formats["flags"].astype(np.uint8) & FLAG_DELAY_UNCALIBRATED) != 0
    ks, values, sigmas = [], [], []
    for code in sorted(set(station[unc].tolist())):
        mine = [b for b in bridges if b.station == code]
        if not mine:
            continue
        lo = np.array([b.valid_from_utc_s for b in mine]) - VALIDITY_SLACK_S
        hi = np.array([b.valid_to_utc_s for b in mine]) + VALIDITY_SLACK_S
        k = np.flatnonzero(unc & (station == code))
        t = np.asarray(formats["utc_emit_s"], float)[k]
        j = np.searchsorted(lo, t, side="right") - 1     # bridges sorted by valid_from
        ok = (j >= 0) & (t <= hi[np.maximum(j, 0)])
        k, j = k[ok], j[ok]
        ks.append(k)
        values.append(np.array([b.relative_delay_s for b in mine])[j])
        sigmas.append(np.array([b.sigma_s for b in mine])[j])
    if not ks:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    return np.concatenate(ks), np.concatenate(values), np.concatenate(sigmas)


def apply_bridges(block: TimeCorrectionBlock, bridges: list[StationDelayCalibration]
                  ) -> TimeCorrectionBlock:
    """``block`` (as the time tagging published it, /hipcal/time/tagged) with the bridges
    in force applied (:func:`bridge_matches`): a bridged format's delay correction is the
    bridge's, its emission UTC and TT move opposite to the delay added (the tag's emission
    time is tag - delay), its ``delay_sigma_s`` is the bridge's, and its flag bit 2 gives
    way to bit 3 (``FLAG_DELAY_BRIDGED``). Formats no bridge covers are as they were."""
    if not len(block):
        return block
    k, value, sigma = bridge_matches(
        {"station": block.station, "flags": block.flags, "utc_emit_s": block.utc_emit_s},
        bridges)
    if not k.size:
        return block
    correction = np.array(block.delay_correction_s, float)
    shift = value - correction[k]
    utc = np.array(block.utc_emit_s, float)
    tt = np.array(block.tt_s, float)
    out_sigma = np.array(block.delay_sigma_s, float)
    flags = np.array(block.flags, np.uint8)
    utc[k] -= shift
    tt[k] -= shift
    correction[k] = value
    out_sigma[k] = sigma
    flags[k] = (flags[k] & ~np.uint8(FLAG_DELAY_UNCALIBRATED)) | np.uint8(FLAG_DELAY_BRIDGED)
    return dataclasses.replace(block, utc_emit_s=utc, tt_s=tt, delay_correction_s=correction,
                               delay_sigma_s=out_sigma, flags=flags)


def delay_sources(formats: dict[str, np.ndarray], bridges: list[StationDelayCalibration],
                  reference_stations: Iterable[str] = REFERENCE_STATIONS
                  ) -> dict[str, np.ndarray]:
    """Each format's delay source (module docstring), its total delay correction, the
    correction's formal error (NaN: none) and its emission UTC with that correction, from
    :func:`latest_formats` and :func:`latest_bridges`. A format of /hipcal/time/corrected
    with flag bit 3 was bridged by the clock already (``clock_bridge``); an uncalibrated one
    (bit 2) that a bridge covers (:func:`bridge_matches`: a bag of before the corrected
    stream carried the bridges, whose bridges are on /hipcal/clock/station_delays only, or
    /hipcal/time/tagged) takes the bridge's correction: emission UTC - (bridge - applied), as
    the tag's emission time moves opposite to a delay added."""
    station = formats["station"].astype(str)
    flags = formats["flags"].astype(np.uint8)
    unc = (flags & FLAG_DELAY_UNCALIBRATED) != 0
    bridged = ((flags & FLAG_DELAY_BRIDGED) != 0) & ~unc
    sigma = formats["delay_sigma_s"].astype(float)
    reference = np.isin(station, list(reference_stations))
    source = np.where(unc, "none", np.where(bridged, "clock_bridge",
                                            np.where(reference, "reference", "handover")))
    source = source.astype(object)
    correction = formats["delay_correction_s"].astype(float).copy()
    out_sigma = np.where(unc, np.nan, sigma)
    utc = formats["utc_emit_s"].astype(float).copy()
    k, value, bridge_sigma = bridge_matches(formats, bridges)
    utc[k] -= value - correction[k]
    correction[k] = value
    out_sigma[k] = bridge_sigma
    source[k] = "clock_bridge"
    return {"format_counter": formats["format_counter"], "obt_ticks": formats["obt_ticks"],
            "station": station, "delay_source": source.astype(str),
            "delay_correction_s": correction, "delay_sigma_s": out_sigma, "utc_emit_s": utc}


def source_shares(times: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """station -> {source: share of the station's formats} (and ``formats``: their count)."""
    out: dict[str, dict[str, float]] = {}
    for code in sorted(set(times["station"].tolist())):
        m = times["station"] == code
        src = times["delay_source"][m]
        out[code] = {s: float(np.mean(src == s)) for s in SOURCES}
        out[code]["formats"] = float(m.sum())
    return out


def format_times(corrected: Iterable[TimeCorrectionBlock],
                 bridges: Iterable[StationDelayCalibration],
                 clock_solutions: Iterable[Any] = ()) -> dict[str, np.ndarray]:
    """The per-format product (``COLUMNS``): :func:`delay_sources`, plus the clock model's
    emission UTC at the format's OBT and its formal error (``hipcal_ros.clock_model``: the
    latest revision of each orbit's solution; NaN where none covers it) and that orbit."""
    from .clock_model import ClockModel
    times = delay_sources(latest_formats(corrected), latest_bridges(bridges))
    ticks = times["obt_ticks"].astype(np.uint64)
    model = ClockModel(list(clock_solutions))
    nan = np.full(ticks.size, np.nan)
    utc, sigma = nan, nan.copy()
    orbit: np.ndarray = np.full(ticks.size, -1, np.int64)
    if len(model) and ticks.size:
        utc, sigma = model.utc_s(ticks)
        which = model.which(ticks)
        orbits = np.array([s.orbit for s in model.solutions], np.int64)
        orbit = np.where(which >= 0, orbits[np.maximum(which, 0)], -1)
    times.update(utc_clock_s=utc, utc_clock_sigma_s=sigma, clock_orbit=orbit)
    return times


def read_times(solutions_bag) -> dict[str, np.ndarray]:
    """:func:`format_times` of a solutions bag (a directory or bare .mcap)."""
    from .bag import BagReader
    from .convert import to_block
    from .topics import CLOCK_SOLUTION, CLOCK_STATION_DELAYS, CORRECTED_TIME, TAGGED_TIME
    reader = BagReader(pathlib.Path(solutions_bag))
    # the corrected stream (the clock's bridges in it); a run of the time tagging alone has
    # the tagged stream only
    times = next((t for t in (CORRECTED_TIME, TAGGED_TIME) if t in reader.topics), None)
    if times is None:
        raise ValueError(f"{solutions_bag}: no {CORRECTED_TIME} nor {TAGGED_TIME} in the bag "
                         "(a solutions bag of hipcal solve/reprocess holds them)")
    topics = [t for t in (times, CLOCK_STATION_DELAYS, CLOCK_SOLUTION) if t in reader.topics]
    by_topic: dict[str, list] = {t: [] for t in topics}
    for raw, msg in reader.decoded(topics):
        by_topic[raw.topic].append(to_block(msg))
    return format_times(by_topic[times], by_topic.get(CLOCK_STATION_DELAYS, []),
                        by_topic.get(CLOCK_SOLUTION, []))


def write_times(times: dict[str, np.ndarray], out) -> pathlib.Path:
    """Write the product to ``out``: Parquet for ``.parquet`` (pyarrow must be installed;
    it is no dependency of hipcal), else CSV (floats in full precision: repr)."""
    out = pathlib.Path(out)
    if out.suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise ValueError("writing .parquet needs pyarrow, which is not installed: "
                             "write .csv instead") from exc
        pq.write_table(pa.table({c: np.asarray(times[c]) for c in COLUMNS}), out)
        return out
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        cols = [np.asarray(times[c]).tolist() for c in COLUMNS]
        w.writerows(zip(*cols))
    return out
