"""The timetag node's figures (seed Figure 8.4 and the lock-ins of section 8.2) and tables,
from /hipcal/time/tagged (the lock-ins: the time tagging's own), /hipcal/time/corrected (the
delays applied: the clock's bridges in them) and /hipcal/time/station_delays; a bag of
before the tagged stream (or of the time tagging alone) gives them from the one it has."""
from __future__ import annotations

import numpy as np

from ...report.registry import Skip, Table, figure, table
from ...report.style import day, day_axis, legend, min_span, new_axes, residual_axis, station_colour
from ...topics import CLOCK_STATION_DELAYS, CORRECTED_TIME, STATION_DELAYS, TAGGED_TIME

CORRECTED = CORRECTED_TIME
TAGGED = TAGGED_TIME
#: the hand-over figure's marker per reference station (its colour is the station's)
REFERENCE_MARKERS = {"PER": "o", "ODW": "s", "GDS": "^", "KRU": "v"}
DELAYS = STATION_DELAYS
BRIDGES = CLOCK_STATION_DELAYS


def latest_formats(blocks) -> dict[str, np.ndarray]:
    """Every format once, from its latest revision, sorted by format counter: arrays
    ``format_counter``, ``utc_emit_s``, ``delay_correction_s``, ``lockin_seconds``,
    ``station``, ``flags``."""
    names = ("format_counter", "utc_emit_s", "delay_correction_s", "lockin_seconds",
             "station", "flags")
    cat = {n: np.concatenate([getattr(b, n) for b in blocks]) for n in names}
    rev = np.concatenate([np.full(len(b), b.revision) for b in blocks])
    # the last of each format after sorting by (format, revision, arrival) is the latest
    order = np.lexsort((np.arange(rev.size), rev, cat["format_counter"]))
    fc = cat["format_counter"][order]
    last = np.r_[fc[1:] != fc[:-1], True] if fc.size else np.zeros(0, bool)
    return {n: v[order][last] for n, v in cat.items()}


def _stream(data, *topics):
    """The blocks of the first of ``topics`` the input has (Skip: none)."""
    for t in topics:
        if data.get(t):
            return data[t]
    raise Skip(f"no {' nor '.join(topics)} in the input")


def _runs(fc: np.ndarray, station: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Start indices of runs of consecutive formats of one station with one value."""
    if fc.size == 0:
        return np.zeros(0, int)
    cut = (np.diff(fc.astype(np.int64)) != 1) | (station[1:] != station[:-1]) | (
        value[1:] != value[:-1])
    return np.r_[0, np.flatnonzero(cut) + 1]


def _steps(x: np.ndarray, y: np.ndarray, starts: np.ndarray):
    """A step function drawn exactly from its runs: each run one horizontal segment."""
    ends = np.r_[starts[1:], x.size] - 1
    xs = np.column_stack([x[starts], x[ends], np.full(starts.size, np.nan)]).ravel()
    ys = np.column_stack([y[starts], y[starts], np.full(starts.size, np.nan)]).ravel()
    return xs, ys


def _truth_per_format(truth, fc: np.ndarray):
    """(mask of formats the truth tagged, true delay correction s, true lock-in s)."""
    tt = truth.time_tagging
    if tt.format_counter.size == 0:
        return None
    k = np.clip(np.searchsorted(tt.format_counter, fc), 0, tt.format_counter.size - 1)
    ok = (tt.format_counter[k] == fc.astype(np.int64)) & tt.tagged[k]
    return ok, tt.delay_correction_s[k], tt.lockin_seconds[k]


@figure("station_delay_corrections", topics=[], optional=[CORRECTED, TAGGED],
        title="Station delay corrections applied per format (cf. seed Figure 8.4)")
def delay_corrections(fig, data, truth):
    """The delay correction added on top of each station's reported delay, per format and
    station (latest revision of the corrected stream, the clock's bridges applied; each run
    of equal corrections is one segment, so the Goldstone jumps show as steps); with the truth, the simulator's correction dashed and
    the applied minus the true correction below."""
    f = latest_formats(_stream(data, CORRECTED, TAGGED))
    if f["format_counter"].size == 0:
        raise Skip("no formats in the corrected time")
    per = _truth_per_format(truth, f["format_counter"]) if truth is not None else None
    axes = new_axes(fig, 2 if per is not None else 1,
                    height_ratios=[3, 1.5] if per is not None else None)
    plotted: dict[str, int] = {}
    for code in sorted(set(f["station"].tolist())):
        m = f["station"] == code
        x, y = day(f["utc_emit_s"][m]), f["delay_correction_s"][m] * 1e3
        xs, ys = _steps(x, y, _runs(f["format_counter"][m], f["station"][m], y))
        axes[0].plot(xs, ys, lw=2.2, color=station_colour(code), label=code)
        plotted[code] = int(m.sum())
        if per is not None:
            ok = per[0] & m
            yt = per[1][ok] * 1e3
            xt, yt2 = _steps(day(f["utc_emit_s"][ok]), yt,
                             _runs(f["format_counter"][ok], f["station"][ok], yt))
            axes[0].plot(xt, yt2, color="0.1", lw=0.9, ls="--")
            res = (f["delay_correction_s"][ok] - per[1][ok]) * 1e3
            axes[1].plot(day(f["utc_emit_s"][ok]), res, ".", ms=2, color=station_colour(code))
            plotted[f"{code} residual"] = int(ok.sum())
    axes[0].set_ylabel("delay correction (ms)")
    if per is not None:
        axes[0].plot([], [], color="0.1", lw=0.9, ls="--", label="truth")
        residual_axis(axes[1])
        axes[1].set_ylabel("applied − true\n(ms)")
    legend(axes[0])
    day_axis(axes[-1])
    return plotted


@figure("handover_delays", topics=[DELAYS],
        title="Relative station delays from hand-overs (cf. seed Figure 8.4)", size_in=(10, 5.5))
def handover_delays(fig, data, truth):
    """Each hand-over's relative delay of a station (colour) against the reference station
    (marker), with its formal error (1 sigma bars); with the truth, the true relative delay (crosses) and the
    error in units of the formal error below."""
    cals = data[DELAYS]
    axes = new_axes(fig, 2 if truth is not None else 1,
                    height_ratios=[3, 1.5] if truth is not None else None)
    plotted: dict[str, int] = {}
    pairs = sorted({(c.station, c.reference_station) for c in cals})
    for st, ref in pairs:
        sel = [c for c in cals if (c.station, c.reference_station) == (st, ref)]
        x = day(np.array([c.utc_s for c in sel]))
        y = np.array([c.relative_delay_s for c in sel]) * 1e3
        s = np.array([c.sigma_s for c in sel]) * 1e3
        marker = REFERENCE_MARKERS.get(ref, "D")   # colour: station, marker: reference
        axes[0].errorbar(x, y, yerr=s, fmt=marker, ms=5, capsize=3, color=station_colour(st),
                         label=f"{st} − {ref}")
        plotted[f"{st}-{ref}"] = len(sel)
        if truth is not None:
            true = np.array([truth.time_tagging.relative_delay_s(c.station, c.reference_station,
                                                                 c.utc_s + 1.0) for c in sel])
            axes[0].plot(x, true * 1e3, "x", color="0.1", ms=8)
            axes[1].plot(x, (y - true * 1e3) / s, marker, ms=5, color=station_colour(st))
            plotted[f"{st}-{ref} residual"] = len(sel)
    axes[0].set_ylabel("relative delay (ms)")
    min_span(axes[0], day(np.array([c.utc_s for c in cals])))
    if truth is not None:
        _truth_and_sigma(axes[0], axes[1])
    legend(axes[0])
    day_axis(axes[-1])
    return plotted


@figure("lockins", topics=[], optional=[TAGGED, CORRECTED],
        title="Lock-in errors found and removed (section 8.2)", size_in=(10, 5.5))
def lockins(fig, data, truth):
    """Whole-second tagging errors found and removed, per format and station (formats with
    none are not drawn; the faint bar in each station's colour shows which formats it tagged); with the
    truth, the true lock-in per format (dashed) and the formats where the two differ."""
    f = latest_formats(_stream(data, TAGGED, CORRECTED))
    if f["format_counter"].size == 0:
        raise Skip("no formats in the tagged time")
    per = _truth_per_format(truth, f["format_counter"]) if truth is not None else None
    axes = new_axes(fig, 2 if per is not None else 1,
                    height_ratios=[3, 1.2] if per is not None else None)
    ax = axes[0]
    plotted: dict[str, int] = {}
    lock = f["lockin_seconds"].astype(int)
    x = day(f["utc_emit_s"])
    for code in sorted(set(f["station"].tolist())):
        m = f["station"] == code
        xs, ys = _steps(x[m], np.zeros(m.sum()), _runs(f["format_counter"][m],
                                                       f["station"][m], np.zeros(m.sum())))
        ax.plot(xs, ys, lw=6, color=station_colour(code), alpha=0.25, solid_capstyle="butt")
        hit = m & (lock != 0)
        ax.plot(x[hit], lock[hit], "o", ms=3, color=station_colour(code),
                label=f"{code}: {int(hit.sum())} format(s) with a lock-in")
        plotted[code] = int(hit.sum())
    ax.set_ylabel("lock-in removed (s)")
    top = max(1, int(np.abs(lock).max(initial=0)))
    ax.set_ylim(-top - 0.5, top + 0.5)
    ax.set_yticks(np.arange(-top, top + 1))
    if per is not None:
        ok = per[0]
        true = per[2].astype(int)
        starts = _runs(f["format_counter"][ok], f["station"][ok], true[ok])
        ends = np.r_[starts[1:], int(ok.sum())] - 1
        keep = true[ok][starts] != 0               # the true lock-in stretches only
        if keep.any():
            xo, yo = x[ok], true[ok].astype(float)
            xs = np.column_stack([xo[starts[keep]], xo[ends[keep]],
                                  np.full(int(keep.sum()), np.nan)]).ravel()
            ys = np.column_stack([yo[starts[keep]], yo[starts[keep]],
                                  np.full(int(keep.sum()), np.nan)]).ravel()
            ax.plot(xs, ys, color="0.1", lw=1.0, ls="--", label="truth")
        wrong = ok & (lock != true)
        axes[1].plot(x[ok & ~wrong], (lock - true)[ok & ~wrong], ".", ms=2, color="0.5",
                     label="as the truth")
        axes[1].plot(x[wrong], (lock - true)[wrong], "o", ms=3, color="tab:red",
                     label="differs")
        legend(axes[1])
        axes[1].set_ylabel("found − true (s)")
        axes[1].set_ylim(-top - 0.5, top + 0.5)
        axes[1].set_title(f"{int(wrong.sum())} of {int(ok.sum())} formats differ from the truth",
                          fontsize="small")
        plotted["residual"] = int(ok.sum())
    legend(ax)
    day_axis(axes[-1])
    return plotted


@table("station_delay_table", topics=[DELAYS], title="Hand-over delay calibrations")
def station_delay_table(data, truth) -> Table:
    """One row per StationDelayCalibration (and the truth when given)."""
    rows, values = [], []
    for c in data[DELAYS]:
        v = [c.station, c.reference_station, float(day(c.utc_s)), c.relative_delay_s * 1e3,
             c.sigma_s * 1e6, int(c.n_samples)]
        cells = [v[0], v[1], f"{v[2]:.4f}", f"{v[3]:.3f}", f"{v[4]:.1f}", str(v[5])]
        if truth is not None:
            true = truth.time_tagging.relative_delay_s(c.station, c.reference_station,
                                                       c.utc_s + 1.0)
            v += [true * 1e3, (c.relative_delay_s - true) / c.sigma_s]
            cells += [f"{v[6]:.3f}", f"{v[7]:+.2f}"]
        rows.append(tuple(cells))
        values.append(tuple(v))
    columns = ("station", "reference", "mission day", "relative delay (ms)", "sigma (µs)",
               "tags used") + (("truth (ms)", "error / sigma") if truth is not None else ())
    return Table(columns, rows, values)


@table("lockin_table", topics=[], optional=[TAGGED, CORRECTED],
       title="Lock-in stretches found")
def lockin_table(data, truth) -> Table:
    """Consecutive formats of one station with one lock-in error (latest revisions)."""
    f = latest_formats(_stream(data, TAGGED, CORRECTED))
    lock = f["lockin_seconds"].astype(int)
    starts = _runs(f["format_counter"], f["station"], lock)
    ends = np.r_[starts[1:], lock.size] - 1
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for a, b in zip(starts, ends):
        if lock[a] == 0:
            continue
        v = (str(f["station"][a]), int(f["format_counter"][a]), int(f["format_counter"][b]),
             int(lock[a]), float(day(f["utc_emit_s"][a])))
        values.append(v)
        rows.append((v[0], str(v[1]), str(v[2]), f"{v[3]:+d}", f"{v[4]:.4f}"))
    return Table(("station", "first format", "last format", "lock-in (s)", "mission day"),
                 rows, values, note=f"{int((lock != 0).sum())} of {lock.size} formats carried "
                 "a lock-in error." if rows else f"No lock-in found in {lock.size} formats.")


@figure("station_delays_8_4", topics=[DELAYS], optional=[BRIDGES, CORRECTED, TAGGED],
        title="Station delay corrections from hand-overs and clock bridges (seed Figure 8.4)",
        size_in=(10, 6.0))
def station_delays_8_4(fig, data, truth):
    """The seed's Figure 8.4 over the whole span: each station's delay correction relative to
    the references, from hand-overs (filled circles, at the hand-over) and from the clock's
    bridges across passes no hand-over ties (open diamonds, at the middle of the stretch they
    hold for, the stretch as a horizontal bar; the latest revision of each orbit's), with
    1 sigma error bars; colour: the station. Hand-overs against a station that is not a
    reference (a chained tie, e.g. Kourou - Goldstone) and between references are left out
    (they are in the hand-over figure). With the truth, the true corrections (crosses) and
    each one's error in units of its formal error below."""
    from ...corrected_times import delay_sources, latest_bridges
    from ...corrected_times import latest_formats as latest
    bridges = latest_bridges(data.get(BRIDGES, []))
    if data.get(CORRECTED) or data.get(TAGGED):
        t = delay_sources(latest(_stream(data, CORRECTED, TAGGED)), [])
        refs = set(t["station"][t["delay_source"] == "reference"].tolist())
    else:
        refs = {r for b in bridges for r in b.reference_station.split("+")}
    cals = [c for c in data[DELAYS] if c.reference_station in refs and c.station not in refs]
    if not cals and not bridges:
        raise Skip("no hand-over and no bridged delay")
    axes = new_axes(fig, 2 if truth is not None else 1,
                    height_ratios=[3, 1.5] if truth is not None else None)
    plotted: dict[str, int] = {}
    for kind, items, marker, filled in (("hand-over", cals, "o", True),
                                        ("bridge", bridges, "D", False)):
        for st in sorted({c.station for c in items}):
            sel = [c for c in items if c.station == st]
            if kind == "bridge":
                lo = np.array([c.valid_from_utc_s for c in sel])
                hi = np.array([c.valid_to_utc_s for c in sel])
                x = day(0.5 * (lo + hi))
                xerr = 0.5 * (day(hi) - day(lo))
            else:
                x, xerr = day(np.array([c.utc_s for c in sel])), None
            y = np.array([c.relative_delay_s for c in sel]) * 1e3
            s = np.array([c.sigma_s for c in sel]) * 1e3
            colour = station_colour(st)
            axes[0].errorbar(x, y, yerr=s, xerr=xerr, fmt=marker, ms=5, capsize=3,
                             color=colour, mfc=colour if filled else "none",
                             label=f"{st} {kind}")
            plotted[f"{st} {kind}"] = len(sel)
            if truth is not None:
                true = np.array([_true_relative(truth, c) for c in sel])
                axes[0].plot(x, true * 1e3, "x", color="0.1", ms=7)
                axes[1].plot(x, (y - true * 1e3) / s, marker, ms=5, color=colour,
                             mfc=colour if filled else "none")
                plotted[f"{st} {kind} residual"] = len(sel)
    axes[0].set_ylabel("delay correction (ms)")
    min_span(axes[0], day(np.array([c.utc_s for c in cals + bridges])))
    if truth is not None:
        _truth_and_sigma(axes[0], axes[1])
    legend(axes[0])
    day_axis(axes[-1])
    return plotted


def _truth_and_sigma(values_ax, sigma_ax) -> None:
    """The truth's legend entry on the values' axes, and the error / sigma axes with their
    +-3 sigma lines (the delay figures' lower panel)."""
    values_ax.plot([], [], "x", color="0.1", label="truth")
    residual_axis(sigma_ax)
    for v in (-3, 3):
        sigma_ax.axhline(v, color="0.6", lw=0.8, ls=":")
    sigma_ax.set_ylabel("error / sigma")


def _true_relative(truth, c) -> float:
    """The true value of a hand-over's or a bridge's relative delay."""
    if c.method == "clock_bridge":
        from .accuracy import bridge_errors
        e = bridge_errors([c], truth.time_tagging)["error_s"]
        return float(c.relative_delay_s - e[0]) if e.size else np.nan
    return truth.time_tagging.relative_delay_s(c.station, c.reference_station, c.utc_s + 1.0)


@table("station_delay_sources", topics=[], optional=[CORRECTED, TAGGED, BRIDGES],
       title="Share of each station's formats by delay source")
def station_delay_sources(data, truth) -> Table:
    """Per station: formats, and the share whose delay is a reference's, a hand-over's, a
    clock bridge's or none (hipcal_ros.corrected_times; latest revisions)."""
    from ...corrected_times import SOURCES, delay_sources, latest_bridges
    from ...corrected_times import latest_formats as latest
    times = delay_sources(latest(_stream(data, CORRECTED, TAGGED)),
                          latest_bridges(data.get(BRIDGES, [])))
    rows, values = [], []
    for code in sorted(set(times["station"].tolist())):
        src = times["delay_source"][times["station"] == code]
        share = [float(np.mean(src == s)) for s in SOURCES]
        values.append((code, int(src.size), *share))
        rows.append((code, str(src.size)) + tuple(f"{v * 100:.1f} %" for v in share))
    return Table(("station", "formats") + SOURCES, rows, values)
