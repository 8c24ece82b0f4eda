"""The clock node's figures (seed Figures 8.5-8.7) and its per-orbit table, from
/hipcal/clock/solution evaluated with :mod:`hipcal_ros.clock_model` (and the orbit events,
when present, to mark eclipses and perigees)."""
from __future__ import annotations

import numpy as np

from ...blocks import ClockSolution
from ...clock_model import ClockModel
from ...mission.constants import OBT_TICK_HZ
from ...mission.timescales import LEAP_SECOND_UTC_S, tai_minus_utc_s
from ...report.registry import Skip, Table, figure, table
from ...report.style import (
    TRUTH,
    day,
    day_axis,
    legend,
    new_axes,
    plain_y,
    residual_axis,
    with_gaps,
)
from ...topics import CLOCK_SOLUTION
from ..orbit.report import EVENTS, latest_events

CLOCK = CLOCK_SOLUTION
#: spacing of the evaluation grid inside each solution, s
GRID_S = 60.0
#: a hole in the truth comparison longer than this (days) is not bridged by lines
GAP_DAYS = 300.0 / 86400
#: orbits in the within-orbit figure (Figures 8.6, 8.7 cover four)
WITHIN_ORBITS = 4
QUALITY_NAMES = {ClockSolution.QUALITY_FEW_TAGS: "few tags",
                 ClockSolution.QUALITY_SINGLE_STATION: "one station",
                 ClockSolution.QUALITY_COUNTER_RESET: "counter reset",
                 ClockSolution.QUALITY_OUTLIERS: "outliers",
                 ClockSolution.QUALITY_NO_DATA: "no data"}


def _model(data) -> ClockModel:
    model = ClockModel(data[CLOCK])
    if len(model) == 0:
        raise Skip("no clock solution carries a model (all flagged no data)")
    return model


def evaluate(model: ClockModel, solutions=None, step_s: float = GRID_S) -> dict[str, np.ndarray]:
    """Each solution (latest revisions) on a grid of ``step_s`` within its span, every
    solution evaluated by itself (``orbit`` given, so a counter reset cannot mix them):
    ``obt_s``, ``utc_s``, ``sigma_s`` (formal error of the offset), ``rate``, ``index``
    (into ``model.solutions``)."""
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("obt_s", "utc_s", "sigma_s", "rate",
                                                       "index")}
    for i, s in enumerate(model.solutions if solutions is None else solutions):
        a, b = s.obt_start_ticks / OBT_TICK_HZ, s.obt_end_ticks / OBT_TICK_HZ
        n = max(2, int(np.ceil((b - a) / step_s)) + 1)
        ticks = np.unique(np.round(np.linspace(a, b, n) * OBT_TICK_HZ).astype(np.uint64))
        ticks = ticks[(ticks >= s.obt_start_ticks) & (ticks <= s.obt_end_ticks)]
        orbit = np.full(ticks.size, s.orbit)
        utc, sigma = model.utc_s(ticks, orbit)
        out["obt_s"].append(ticks / OBT_TICK_HZ)
        out["utc_s"].append(utc)
        out["sigma_s"].append(sigma)
        out["rate"].append(model.rate(ticks, orbit))
        out["index"].append(np.full(ticks.size, i))
    return {k: np.concatenate(v) for k, v in out.items()}


def break_utc_s(model: ClockModel, solutions=None) -> np.ndarray:
    """UTC of every break (discontinuity) the solutions carry, in time order."""
    out = []
    for s in model.solutions if solutions is None else solutions:
        if len(s.break_obt_s):
            ticks = np.round(np.asarray(s.break_obt_s) * OBT_TICK_HZ).astype(np.uint64)
            utc, _ = model.utc_s(ticks, np.full(ticks.size, s.orbit))
            out.append(utc[np.isfinite(utc)])
    return np.sort(np.concatenate(out)) if out else np.zeros(0)


def mark_breaks(axes, x_of_utc, model: ClockModel, solutions, truth, t0: float,
                t1: float) -> int:
    """Vertical lines at the solutions' breaks (and the truth's, dashed); the count drawn."""
    found = break_utc_s(model, solutions)
    for i, u in enumerate(found):
        for ax in axes:
            ax.axvline(x_of_utc(u), color="tab:purple", lw=1.2,
                       label="clock break" if i == 0 else None)
    if truth is not None:
        true = truth.clock.break_utc_s
        for i, u in enumerate(true[(true >= t0) & (true <= t1)]):
            for ax in axes:
                ax.axvline(x_of_utc(u), color="tab:purple", lw=1.0, ls="--",
                           label="true break" if i == 0 else None)
    return int(found.size)


def leaps_since_s(utc0_s: float, utc_s: np.ndarray) -> np.ndarray:
    """Leap seconds inserted between utc0_s and each instant, s: removed from OBT − UTC on
    the span's plot so that its steps do not hide the drift (rates are unaffected)."""
    return tai_minus_utc_s(np.asarray(utc_s, float)) - tai_minus_utc_s(utc0_s)


def residual_ylim(ax, residuals: np.ndarray, sigmas: np.ndarray) -> None:
    """Y limits that show the residuals and their usual error band: an orbit whose level
    only a weak prior holds (every format uncalibrated: sigma ~0.1 s) must not flatten the
    rest; its band runs off the axis instead."""
    r = np.abs(np.asarray(residuals, float))
    s = np.asarray(sigmas, float)
    r, s = r[np.isfinite(r)], s[np.isfinite(s)]
    if r.size:
        top = max(float(r.max()), float(np.percentile(s, 90)) if s.size else 0.0) * 1.15
        if top > 0:
            ax.set_ylim(-top, top)


def fit_ylim(ax, values: np.ndarray) -> None:
    """Y limits from the estimate's own values (an overlay such as the truth's rate spike at
    a heater anomaly must not squash them), with a margin."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size:
        lo, hi = float(v.min()), float(v.max())
        pad = 0.1 * (hi - lo) or 0.1 * abs(hi) or 1.0
        ax.set_ylim(lo - pad, hi + pad)


def _gaps(x: np.ndarray, index: np.ndarray) -> np.ndarray:
    """x with NaN inserted between solutions (a line never joins two fits)."""
    cut = np.flatnonzero(np.diff(index) != 0) + 1
    return np.insert(x.astype(float), cut, np.nan)


def _offset_unit(values_s: np.ndarray) -> tuple[float, str]:
    span = np.nanmax(values_s) - np.nanmin(values_s) if np.isfinite(values_s).any() else 0.0
    return (1e3, "ms") if span < 10 else (1.0, "s")


def _truth_clock(truth):
    if truth is None or truth.clock.obt_s.size == 0:
        return None
    return truth.clock


def _truth_orbit_rates(truth, utc_mid: np.ndarray):
    """Truth per orbit (mean, min, max rate) of the orbit holding each instant, or None."""
    if truth is None:
        return None
    o = truth.orbit_events.orbits
    if "clock_rate_mean" not in o or not len(o["clock_rate_mean"]):
        return None
    k = np.searchsorted(o["apogee_utc_s"], utc_mid, side="right") - 1
    ok = (k >= 0) & (utc_mid < o["next_apogee_utc_s"][np.clip(k, 0, None)])
    k = np.clip(k, 0, None)
    return ok, o["clock_rate_mean"][k], o["clock_rate_min"][k], o["clock_rate_max"][k]


@figure("clock_offset_rate_span", topics=[CLOCK],
        title="On-board time: OBT − UTC and its rate over the span (cf. seed Figure 8.5)",
        size_in=(10, 7.5))
def offset_and_rate_span(fig, data, truth):
    """Top: OBT − UTC from the clock solutions (each orbit's latest revision, evaluated
    every 60 s), relative to its first value, leap seconds removed (a dash-dotted line marks each). Middle: its rate d(OBT − UTC)/dt in µs/s: the
    line from the splines' derivative, the points each orbit's mean with bars from its
    minimum to its maximum (the solution's fields). With the truth: the simulator's clock
    (dashed, crosses) and the estimate minus the truth below. Breaks (discontinuities the
    solutions carry) are purple lines, the truth's dashed."""
    model = _model(data)
    g = evaluate(model)
    ok = np.isfinite(g["utc_s"])
    utc0 = g["utc_s"][ok][0]
    obt_minus_utc = g["obt_s"] - g["utc_s"] - leaps_since_s(utc0, g["utc_s"])
    ref = obt_minus_utc[ok][0]
    scale, unit = _offset_unit(obt_minus_utc - ref)
    leaps = LEAP_SECOND_UTC_S[(LEAP_SECOND_UTC_S > utc0)
                              & (LEAP_SECOND_UTC_S <= np.nanmax(g["utc_s"]))]
    sols = model.solutions
    mid_utc = np.array([np.nanmedian(g["utc_s"][g["index"] == i]) for i in range(len(sols))])
    mean = np.array([s.mean_rate for s in sols]) * 1e6
    lo = np.array([s.min_rate for s in sols]) * 1e6
    hi = np.array([s.max_rate for s in sols]) * 1e6
    tc = _truth_clock(truth)
    tr = _truth_orbit_rates(truth, mid_utc)
    n_res = (tc is not None) + (tr is not None)
    axes = new_axes(fig, 2 + n_res, height_ratios=[3, 3] + [1.4] * n_res)
    ax_off, ax_rate = axes[0], axes[1]
    ax_res = axes[2] if tc is not None else None
    ax_rres = axes[-1] if tr is not None else None
    x = day(g["utc_s"])
    ax_off.plot(_gaps(x, g["index"]), _gaps((obt_minus_utc - ref) * scale, g["index"]),
                lw=1.2, label="clock solutions")
    ax_off.set_ylabel(f"OBT − UTC − c\n({unit})")
    for i, u in enumerate(leaps):
        for ax in (ax_off, ax_rate):
            ax.axvline(day(u), color="0.5", lw=1.0, ls="-.",
                       label="leap second (removed above)" if i == 0 else None)
    ax_off.set_title(f"c = {ref:,.3f} s (the first value)".replace(",", " ").replace("-", "−"),
                     loc="left", fontsize="small")
    ax_rate.plot(_gaps(x, g["index"]), _gaps(g["rate"] * 1e6, g["index"]), lw=0.8,
                 color="tab:blue", alpha=0.6, label="spline derivative")
    ax_rate.errorbar(day(mid_utc), mean, yerr=[mean - lo, hi - mean], fmt="o", ms=5,
                     capsize=3, color="tab:orange", label="orbit mean (min–max)")
    ax_rate.set_ylabel("rate d(OBT − UTC)/dt\n(µs/s)")
    plotted = {"offset": int(ok.sum()), "rate": int(np.isfinite(g["rate"]).sum()),
               "orbit_rates": len(sols),
               "breaks": mark_breaks([ax_off, ax_rate], day, model, None, truth,
                                     np.nanmin(g["utc_s"]), np.nanmax(g["utc_s"]))}
    if tc is not None and ax_res is not None:
        inside = (tc.utc_s >= np.nanmin(g["utc_s"])) & (tc.utc_s <= np.nanmax(g["utc_s"]))
        ax_off.plot(day(tc.utc_s[inside]), (-tc.utc_minus_obt_s[inside] - ref - leaps_since_s(
            utc0, tc.utc_s[inside])) * scale, **TRUTH)
        ax_rate.plot(day(tc.utc_s[inside]), tc.rate[inside] * 1e6, color="0.25", lw=0.6,
                     ls="--", label="truth")
        ticks = np.round(tc.obt_s[inside] * OBT_TICK_HZ).astype(np.uint64)
        utc, sigma = model.utc_s(ticks)
        res = (utc - tc.utc_s[inside]) * 1e6
        good = np.isfinite(res)
        xr, yr, sr = with_gaps(day(tc.utc_s[inside][good]), res[good], sigma[good] * 1e6,
                               max_step=GAP_DAYS)
        ax_res.plot(xr, yr, lw=1.2)
        ax_res.fill_between(xr, -sr, sr, color="tab:green", alpha=0.4, lw=0,
                            label="±1σ formal")
        ax_res.set_ylabel("UTC est −\ntruth (µs)")
        residual_axis(ax_res)
        residual_ylim(ax_res, res[good], sigma[good] * 1e6)
        legend(ax_res)
        plotted.update(offset_truth=int(inside.sum()), offset_residual=int(good.sum()))
    if tr is not None and ax_rres is not None:
        okr, tmean, tmin, tmax = tr
        ax_rate.plot(day(mid_utc[okr]), tmean[okr] * 1e6, "x", color="0.1", ms=8,
                     label="truth orbit mean")
        ax_rres.plot(day(mid_utc[okr]), (mean[okr] - tmean[okr] * 1e6) * 1e3, "o", ms=5,
                     color="tab:orange")
        ax_rres.set_ylabel("mean rate −\ntruth (ns/s)")
        residual_axis(ax_rres)
        plotted.update(orbit_rate_truth=int(okr.sum()), orbit_rate_residual=int(okr.sum()))
    fit_ylim(ax_rate, np.r_[g["rate"] * 1e6, lo, hi])
    for ax in axes:
        plain_y(ax)
    legend(axes[0])
    legend(axes[1])
    day_axis(axes[-1])
    return plotted


def _first_run(model: ClockModel, n: int) -> list:
    """The first ``n`` consecutive orbits with solutions (fewer if the bag has fewer)."""
    sols = sorted(model.solutions, key=lambda s: s.orbit)
    best: list = []
    run: list = []
    for s in sols:
        run = run + [s] if run and s.orbit == run[-1].orbit + 1 else [s]
        if len(run) > len(best):
            best = list(run)
        if len(best) >= n:
            break
    return best[:n]


def detrend(t_s: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """y minus its straight-line least-squares fit in t (finite samples), and the slope:
    the within-orbit figures show the variations around the mean drift."""
    ok = np.isfinite(t_s) & np.isfinite(y)
    slope, icept = np.polyfit(t_s[ok] - t_s[ok][0], y[ok], 1)
    return y - (icept + slope * (t_s - t_s[ok][0])), float(slope)


@figure("clock_within_orbits", topics=[CLOCK], optional=[EVENTS],
        title="On-board time within orbits (cf. seed Figures 8.6, 8.7)", size_in=(10, 7.5))
def within_orbits(fig, data, truth):
    """Up to four consecutive orbits: OBT − UTC minus its mean drift (straight line over
    the orbits shown) in ms and the rate d(OBT − UTC)/dt in µs/s against hours since the
    first orbit's start; eclipses shaded and perigees marked (dotted) when the orbit events
    are in the input. With the truth: the simulator's clock dashed and the estimated UTC
    minus the true UTC with its ±1σ formal error."""
    model = _model(data)
    chosen = _first_run(model, WITHIN_ORBITS)
    g = evaluate(model, chosen)
    ok = np.isfinite(g["utc_s"])
    t0 = g["utc_s"][ok][0]
    hours = (g["utc_s"] - t0) / 3600
    obt_minus_utc = g["obt_s"] - g["utc_s"] - leaps_since_s(t0, g["utc_s"])
    dev, slope = detrend(g["utc_s"], obt_minus_utc)
    tc = _truth_clock(truth)
    axes = new_axes(fig, 3 if tc is not None else 2,
                    height_ratios=[3, 3, 1.6] if tc is not None else None)
    axes[0].plot(_gaps(hours, g["index"]), _gaps(dev * 1e3, g["index"]), lw=1.2,
                 label=f"orbits {chosen[0].orbit}–{chosen[-1].orbit}")
    axes[0].set_ylabel(f"OBT − UTC − drift\n(ms; drift {slope * 1e6:.4f} µs/s)")
    axes[1].plot(_gaps(hours, g["index"]), _gaps(g["rate"] * 1e6, g["index"]), lw=1.2,
                 color="tab:orange", label="rate")
    axes[1].set_ylabel("rate d(OBT − UTC)/dt\n(µs/s)")
    t1 = np.nanmax(g["utc_s"])
    plotted = {"offset": int(ok.sum()), "rate": int(np.isfinite(g["rate"]).sum()),
               "orbits": len(chosen),
               "breaks": mark_breaks(axes[:2], lambda u: (u - t0) / 3600, model, chosen, truth,
                                     t0, t1)}
    if EVENTS in data:
        ev = latest_events(data[EVENTS])
        entries = sorted(e.utc_s for (_, k), e in ev.items() if k == "eclipse_entry")
        exits = sorted(e.utc_s for (_, k), e in ev.items() if k == "eclipse_exit")
        shaded = 0
        for a in entries:
            b = next((x for x in exits if x > a), None)
            if b is not None and a < t1 and b > t0:
                for ax in axes[:2]:
                    ax.axvspan((a - t0) / 3600, (b - t0) / 3600, color="0.6", alpha=0.3, lw=0,
                               label="eclipse" if shaded == 0 else None)
                shaded += 1
        perigees = [e.utc_s for (_, k), e in ev.items() if k == "perigee" and t0 <= e.utc_s <= t1]
        for i, p in enumerate(perigees):
            for ax in axes[:2]:
                ax.axvline((p - t0) / 3600, color="tab:red", ls=":", lw=1,
                           label="perigee" if i == 0 else None)
        plotted.update(eclipses=shaded, perigees=len(perigees))
    if tc is not None:
        inside = (tc.utc_s >= t0) & (tc.utc_s <= t1)
        th = (tc.utc_s[inside] - t0) / 3600
        true_dev = (-tc.utc_minus_obt_s[inside] - leaps_since_s(t0, tc.utc_s[inside])) - (
            np.interp(tc.utc_s[inside], g["utc_s"][ok], (obt_minus_utc - dev)[ok]))
        axes[0].plot(th, true_dev * 1e3, **TRUTH)
        axes[1].plot(th, tc.rate[inside] * 1e6, **TRUTH)
        ticks = np.round(tc.obt_s[inside] * OBT_TICK_HZ).astype(np.uint64)
        utc, sigma = model.utc_s(ticks)
        res = (utc - tc.utc_s[inside]) * 1e6
        good = np.isfinite(res)
        xr, yr, sr = with_gaps(th[good], res[good], sigma[good] * 1e6,
                               max_step=GAP_DAYS * 24)
        axes[2].plot(xr, yr, lw=1.2)
        axes[2].fill_between(xr, -sr, sr, color="tab:green", alpha=0.4, lw=0,
                             label="±1σ formal")
        residual_axis(axes[2])
        residual_ylim(axes[2], res[good], sigma[good] * 1e6)
        axes[2].set_ylabel("UTC est −\ntruth (µs)")
        legend(axes[2])
        plotted.update(offset_truth=int(inside.sum()), residual=int(good.sum()))
    fit_ylim(axes[1], g["rate"] * 1e6)
    for ax in axes:
        plain_y(ax)
    legend(axes[0])
    legend(axes[1])
    axes[-1].set_xlabel(f"hours since UTC mission day {float(day(t0)):.4f}")
    return plotted


def quality_text(bits: int) -> str:
    return ", ".join(n for b, n in QUALITY_NAMES.items() if bits & b) or "nominal"


@table("clock_table", topics=[CLOCK], title="Clock solutions per orbit (latest revision)")
def clock_table(data, truth) -> Table:
    """One row per orbit: the latest revision's fit figures and rates (µs/s); with the
    truth, the true mean rate of that orbit."""
    model = ClockModel(data[CLOCK])
    by_orbit: dict[int, ClockSolution] = {}
    for s in data[CLOCK]:      # also the no-data ones, which the model leaves out
        if s.orbit not in by_orbit or s.revision >= by_orbit[s.orbit].revision:
            by_orbit[s.orbit] = s
    if not by_orbit:
        raise Skip("no clock solution")
    rows: list[tuple[str, ...]] = []
    values: list[tuple] = []
    for orbit, s in sorted(by_orbit.items()):
        span_h = (s.obt_end_ticks - s.obt_start_ticks) / OBT_TICK_HZ / 3600
        v: list = [orbit, int(s.revision), span_h, int(s.n_used), int(s.n_rejected),
             s.rms_residual_s * 1e6, s.mean_rate * 1e6, s.min_rate * 1e6, s.max_rate * 1e6,
             len(s.break_obt_s), quality_text(int(s.quality))]
        cells = [str(v[0]), str(v[1]), f"{v[2]:.2f}", str(v[3]), str(v[4]), f"{v[5]:.1f}",
                 f"{v[6]:.5f}", f"{v[7]:.5f}", f"{v[8]:.5f}", str(v[9]), v[10]]
        if truth is not None:
            mid_tick = np.array([(s.obt_start_ticks + s.obt_end_ticks) // 2], dtype=np.uint64)
            utc_mid, _ = model.utc_s(mid_tick, np.array([orbit]))
            tr = _truth_orbit_rates(truth, utc_mid) if np.isfinite(utc_mid).all() else None
            if tr is not None and tr[0][0]:
                v += [tr[1][0] * 1e6, (s.mean_rate - tr[1][0]) * 1e9]
                cells += [f"{v[-2]:.5f}", f"{v[-1]:+.2f}"]
            else:
                v += [None, None]
                cells += ["–", "–"]
        rows.append(tuple(cells))
        values.append(tuple(v))
    columns = ("orbit", "revision", "span (h)", "tags used", "rejected", "rms residual (µs)",
               "mean rate (µs/s)", "min rate (µs/s)", "max rate (µs/s)", "breaks",
               "quality") + (("truth mean rate (µs/s)", "mean − truth (ns/s)")
                             if truth is not None else ())
    return Table(columns, rows, values,
                 note="rate = d(OBT − UTC)/dt; 1 µs/s = 10⁻⁶.")
