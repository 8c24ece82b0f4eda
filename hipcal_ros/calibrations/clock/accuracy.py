"""The clock node's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``, benchmarks,
reports): clock solutions against the simulator's truth. Never used by the pipeline itself.

Two yardsticks, because the clock node fits the corrected times it is given: the model
against the true TT - OBT (``offset_*``: what a user gets), and against the true TT - OBT
shifted by the station delay error left in each corrected format (``fit_*``: the truth knows
each format's true delay correction; the residual of the timetag's calibration, e.g. a
reference station's own delay error, is invisible to the clock node). Both at every format's
OBT, those inside a heater shift's transition included (issue 23: a check that left out
+-120 s around the true breaks never saw the formats a step model put 3 ms wrong there), with
the latest revision of each orbit and of each format; and the model against the truth at
every OBT of the solutions' spans no time tag holds (``untagged_*``: each format counter in a
gap between passes or at a hand-over, OBT = counter x FORMAT_TICKS; the truth has the clock
at every OBT), with the fractions within 1/2/3 sigma (a Gaussian's: 68.3 / 95.4 / 99.7 %).
"""
from __future__ import annotations

import numpy as np

from ...accuracy import check
from ...blocks import FLAG_DELAY_UNCALIBRATED
from ...mission.constants import OBT_TICK_HZ
from ...topics import CLOCK_SOLUTION, CORRECTED_TIME, TAGGED_TIME

#: how close (OBT s) a break found must be to a true one to be matched with it
BREAK_MATCH_S = 120.0


def latest_solutions(solutions) -> dict:
    best: dict = {}
    for s in solutions:
        if s.orbit not in best or s.revision >= best[s.orbit].revision:
            best[s.orbit] = s
    return best


def latest_formats(corrected) -> dict[str, np.ndarray]:
    """The latest revision of each corrected format, as arrays sorted by format counter."""
    rows: dict[int, tuple] = {}
    for b in corrected:
        for i, f in enumerate(b.format_counter.tolist()):
            if f not in rows or rows[f][-1] <= b.revision:
                rows[f] = (int(b.obt_ticks[i]), float(b.delay_correction_s[i]),
                           int(b.flags[i]), b.revision)
    fc = np.array(sorted(rows), dtype=np.int64)
    return {"format_counter": fc,
            "obt_ticks": np.array([rows[f][0] for f in fc], dtype=np.uint64),
            "delay_correction_s": np.array([rows[f][1] for f in fc]),
            "flags": np.array([rows[f][2] for f in fc], dtype=int)}


def true_mean_rate(clock, lo_s: float, hi_s: float) -> float | None:
    """The truth's mean drift rate over OBT [lo_s, hi_s], a break's shift left out (it is no
    drift); None with 10 samples or fewer."""
    m = (clock.obt_s >= lo_s) & (clock.obt_s <= hi_s)
    for b, d in zip(np.asarray(clock.break_obt_s, float),
                    np.asarray(clock.break_duration_s, float)):
        m &= np.abs(clock.obt_s - b) > d
    return float(np.mean(clock.rate[m])) if m.sum() > 10 else None


def orbit_z(solutions: dict, formats: dict, truth) -> dict[int, dict[str, float]]:
    """One z = (model - truth) / sigma per closed orbit (latest revision, quality 0) and
    yardstick, as formats within an orbit share most of their error: ``offset`` at the
    orbit's middle format of calibrated delay, ``offset_uncalibrated`` at its middle format of
    uncalibrated delay (if it has one), ``mean_rate`` the orbit's mean drift rate against the
    truth's mean over the same span (a break's shift itself is no drift). ``formats``:
    :func:`latest_formats`."""
    from ...clock_model import offset_s
    from ...mission.constants import OBT_TICK_HZ
    clock = truth.clock
    f = formats
    obt_s = f["obt_ticks"] / OBT_TICK_HZ
    uncalibrated = (f["flags"] & FLAG_DELAY_UNCALIBRATED) != 0
    out: dict[int, dict[str, float]] = {}
    for sol in solutions.values():
        if not len(sol.coefficients) or sol.quality:
            continue
        z: dict[str, float] = {}
        lo, hi = sol.obt_start_ticks / OBT_TICK_HZ, sol.obt_end_ticks / OBT_TICK_HZ
        inside = (obt_s >= lo) & (obt_s < hi) & ((f["flags"] & 3) == 0)
        for key, sel in (("offset", inside & ~uncalibrated),
                         ("offset_uncalibrated", inside & uncalibrated)):
            k = np.flatnonzero(sel)
            if k.size:
                x = obt_s[k[k.size // 2]]
                value, sigma = offset_s(sol, [x])
                if sigma[0] > 0:
                    z[key] = float((value[0] - clock.offset_at(np.array([x]))[0]) / sigma[0])
        true_rate = true_mean_rate(clock, lo, hi)
        if true_rate is not None and sol.mean_rate_sigma > 0:
            z["mean_rate"] = (sol.mean_rate - true_rate) / sol.mean_rate_sigma
        out[int(sol.orbit)] = z
    return out


def z_fractions(z: np.ndarray, prefix: str) -> dict[str, float]:
    """``prefix``_within_{1,2,3}_sigma, _rms_z, _max_abs_z and _n of normalised errors z."""
    z = np.abs(np.asarray(z, float))
    if not z.size:
        return {}
    out = {f"{prefix}_within_{k}_sigma": float(np.mean(z <= k)) for k in (1, 2, 3)}
    out.update({f"{prefix}_rms_z": float(np.sqrt(np.mean(z * z))),
                f"{prefix}_max_abs_z": float(z.max()), f"{prefix}_n": float(z.size)})
    return out


def untagged_counters(model, tagged_counters: np.ndarray) -> np.ndarray:
    """Every format counter whose OBT (counter x FORMAT_TICKS) lies in a solution's span and
    that no corrected format holds: the gaps between passes and at hand-overs."""
    from ...mission.constants import FORMAT_TICKS
    spans = [np.arange(-(-int(s.obt_start_ticks) // FORMAT_TICKS),
                       int(s.obt_end_ticks) // FORMAT_TICKS + 1, dtype=np.int64)
             for s in model.solutions]
    every = np.unique(np.concatenate(spans)) if spans else np.zeros(0, np.int64)
    return np.setdiff1d(every, np.asarray(tagged_counters, np.int64))


def untagged(model, tagged_counters: np.ndarray, clock) -> dict[str, float]:
    """The model against the true clock at every untagged OBT of the spans
    (:func:`untagged_counters`): ``untagged_rms_s``, ``untagged_sigma_median_s`` and the z
    fractions (:func:`z_fractions`)."""
    from ...mission.constants import FORMAT_TICKS
    fc = untagged_counters(model, tagged_counters)
    if not fc.size or clock.obt_s.size == 0:
        return {}
    ticks = fc.astype(np.uint64) * np.uint64(FORMAT_TICKS)
    tt, sigma = model.tt_s(ticks)
    obt_s = ticks / OBT_TICK_HZ
    err = tt - obt_s - clock.offset_at(obt_s)
    ok = np.isfinite(err) & np.isfinite(sigma) & (sigma > 0)
    if not ok.any():
        return {}
    out = {"untagged_rms_s": float(np.sqrt(np.mean(err[ok] ** 2))),
           "untagged_sigma_median_s": float(np.median(sigma[ok]))}
    out.update(z_fractions(err[ok] / sigma[ok], "untagged"))
    return out


def _padded(values, n: int) -> np.ndarray:
    """An optional per-break array (empty in bags without it) as n values, NaN if absent."""
    values = np.asarray(values, float)
    return values if values.size == n else np.full(n, np.nan)


def clock_accuracy(solutions, corrected, truth) -> dict[str, float]:
    """Figures of the clock solutions (blocks) against the truth (see the module docstring)."""
    from ...clock_model import ClockModel, offset_s
    from ...mission.constants import FORMAT_TICKS, OBT_TICK_HZ
    clock = truth.clock
    best = latest_solutions(solutions)
    model = ClockModel(best.values())
    fig: dict[str, float] = {"orbits": float(len(best))}
    # breaks: every true break >= 1 ms found within one format, sized within 10 %; one that
    # fell in a gap of the data is located when put in that gap (between the same two formats)
    found = [(b, s, e) for sol in best.values()
             for b, s, e in zip(sol.break_obt_s, sol.break_size_s,
                                _padded(sol.break_size_sigma_s, len(sol.break_obt_s)))]
    t_b, t_s = np.asarray(clock.break_obt_s), np.asarray(clock.break_size_s)
    f = latest_formats(corrected) if corrected else None
    format_obt_s = np.zeros(0) if f is None else f["obt_ticks"] / OBT_TICK_HZ   # sorted
    matched = located = in_gap = sized = size_covered = 0
    loc_err = []
    for b, s in zip(t_b, t_s):
        near = [(fb, fs, fe) for fb, fs, fe in found if abs(fb - b) < BREAK_MATCH_S]
        if near:
            matched += 1
            fb, fs, fe = min(near, key=lambda p: abs(p[0] - b))
            loc_err.append(abs(fb - b))
            gap = (format_obt_s.size > 0 and np.searchsorted(format_obt_s, fb)
                   == np.searchsorted(format_obt_s, b))
            one = abs(fb - b) <= FORMAT_TICKS / OBT_TICK_HZ
            located += one or gap
            in_gap += gap and not one
            sized += abs(fs / s - 1) <= 0.1
            size_covered += abs(fs - s) <= 3 * fe
    fig.update(breaks_true=float(t_b.size), breaks_found=float(matched),
               breaks_located=float(located), breaks_located_in_gap=float(in_gap),
               breaks_sized=float(sized), breaks_size_within_3_sigma=float(size_covered),
               breaks_false=float(sum(1 for fb, _, _ in found
                                      if not np.any(np.abs(t_b - fb) < BREAK_MATCH_S))))
    if loc_err:
        fig["break_location_error_max_s"] = float(max(loc_err))
    if f is None or clock.obt_s.size == 0:
        return fig
    tt = truth.time_tagging
    obt_s = f["obt_ticks"] / OBT_TICK_HZ
    value, sigma = np.full(obt_s.size, np.nan), np.full(obt_s.size, np.nan)
    which = model.which(f["obt_ticks"])
    for i in np.unique(which[which >= 0]):
        m = which == i
        value[m], sigma[m] = offset_s(model.solutions[i], obt_s[m])
    ok = np.isfinite(value) & np.isfinite(sigma) & (sigma > 0)
    true = clock.offset_at(obt_s)
    err = value - true
    # the delay error each corrected format still carries (true correction - applied one)
    k = np.clip(np.searchsorted(tt.format_counter, f["format_counter"]), 0,
                max(tt.format_counter.size - 1, 0))
    known = tt.format_counter.size > 0 and np.array_equal(tt.format_counter[k],
                                                          f["format_counter"])
    calibrated = (f["flags"] & FLAG_DELAY_UNCALIBRATED) == 0
    if ok.any():
        fig["offset_rms_s"] = float(np.sqrt(np.mean(err[ok] ** 2)))
        fig["offset_within_3_sigma"] = float(np.mean(np.abs(err[ok]) <= 3 * sigma[ok]))
        fig["sigma_median_s"] = float(np.median(sigma[ok]))
        fig.update(z_fractions(err[ok] / sigma[ok], "offset"))
    fig.update(untagged(model, f["format_counter"], clock))
    sel = ok & calibrated
    if sel.any():   # the bare truth where the delay is calibrated (to within its error)
        fig["offset_calibrated_rms_s"] = float(np.sqrt(np.mean(err[sel] ** 2)))
        fig["offset_calibrated_chi2"] = float(np.mean((err[sel] / sigma[sel]) ** 2))
        fig["offset_calibrated_within_3_sigma"] = float(np.mean(np.abs(err[sel])
                                                                <= 3 * sigma[sel]))
    sel = ok & ~calibrated
    if sel.any():   # where the level comes from bridging to calibrated passes
        fig["offset_uncalibrated_rms_s"] = float(np.sqrt(np.mean(err[sel] ** 2)))
        fig["offset_uncalibrated_chi2"] = float(np.mean((err[sel] / sigma[sel]) ** 2))
    if known:
        residual_delay = tt.delay_correction_s[k] - f["delay_correction_s"]
        sel = ok & calibrated
        if sel.any():
            e = err[sel] - residual_delay[sel]
            fig["fit_rms_s"] = float(np.sqrt(np.mean(e ** 2)))
            fig["fit_within_3_sigma"] = float(np.mean(np.abs(e) <= 3 * sigma[sel]))
            fig["delay_residual_rms_s"] = float(np.sqrt(np.mean(residual_delay[sel] ** 2)))
    # drift rate: each orbit's mean rate against the truth's mean over the same span
    rate_err, rate_sigma, rate_whole_calibrated = [], [], []
    for sol in best.values():
        if not len(sol.coefficients):
            continue
        lo, hi = sol.obt_start_ticks / OBT_TICK_HZ, sol.obt_end_ticks / OBT_TICK_HZ
        true_rate = true_mean_rate(clock, lo, hi)
        if true_rate is not None:
            rate_err.append(sol.mean_rate - true_rate)
            rate_sigma.append(sol.mean_rate_sigma)
            span = (obt_s >= lo) & (obt_s < hi)
            rate_whole_calibrated.append(sol.quality == 0 and span.any()
                                         and bool(calibrated[span].all()))
    if rate_err:
        r = np.abs(np.array(rate_err))
        whole = np.array(rate_whole_calibrated, bool)
        if whole.any():   # the orbits (quality 0) whose every format has a calibrated delay
            fig["mean_rate_calibrated_error_rms"] = float(np.sqrt(np.mean(r[whole] ** 2)))
            fig["mean_rate_calibrated_error_max"] = float(r[whole].max())
            fig["mean_rate_calibrated_orbits"] = float(whole.sum())
        fig["mean_rate_error_rms"] = float(np.sqrt(np.mean(r ** 2)))
        fig["mean_rate_error_max"] = float(r.max())
        given = np.array(rate_sigma) > 0
        if given.any():
            fig["mean_rate_within_3_sigma"] = float(np.mean(r[given]
                                                            <= 3 * np.array(rate_sigma)[given]))
            fig["mean_rate_sigma_median"] = float(np.median(np.array(rate_sigma)[given]))
    z = orbit_z(best, f, truth)
    if z:   # the yardstick: |error| <= 3 sigma in >= 99 % of orbits
        fig["orbits_within_3_sigma"] = float(np.mean([all(abs(v) <= 3 for v in d.values())
                                                      for d in z.values()]))
        fig["orbits_judged"] = float(len(z))
    return fig


@check("clock")
def clock(solutions, truth) -> tuple[list[str], dict[str, float]]:
    """The clock node's accuracy (module docstring)."""
    from ...convert import to_block
    sols = [to_block(m) for m in solutions.get(CLOCK_SOLUTION, [])]
    if not sols:
        return ["no clock solution in the solutions"], {}
    # the stream the clock fitted (its uncalibrated stretches are where the level comes from
    # bridging): the tagged one (the corrected one in a bag of before it)
    fitted = solutions.get(TAGGED_TIME) or solutions.get(CORRECTED_TIME, [])
    corrected = [to_block(m) for m in fitted]
    fig = clock_accuracy(sols, corrected, truth)
    lines = [f"{int(fig['orbits'])} orbit(s); breaks {int(fig['breaks_true'])} true, "
             f"{int(fig['breaks_found'])} found, {int(fig['breaks_located'])} within one format "
             f"({int(fig['breaks_located_in_gap'])} in a gap of the data), "
             f"{int(fig['breaks_sized'])} sized within 10 %, {int(fig['breaks_false'])} false"]
    if "offset_rms_s" in fig:
        lines.append(f"offset vs truth rms {fig['offset_rms_s'] * 1e6:.1f} us, within 3 sigma "
                     f"{fig['offset_within_3_sigma'] * 100:.0f} % (sigma median "
                     f"{fig['sigma_median_s'] * 1e6:.1f} us)")
    for key, what in (("offset", "every format"), ("untagged", "every untagged OBT")):
        if f"{key}_n" in fig:
            lines.append(f"{what} ({int(fig[f'{key}_n'])}): within 1/2/3 sigma "
                         f"{fig[f'{key}_within_1_sigma'] * 100:.0f} / "
                         f"{fig[f'{key}_within_2_sigma'] * 100:.0f} / "
                         f"{fig[f'{key}_within_3_sigma'] * 100:.0f} %, rms z "
                         f"{fig[f'{key}_rms_z']:.2f}")
    if "fit_rms_s" in fig:
        lines.append(f"fit vs truth + the station delay error left in the corrected times "
                     f"({fig['delay_residual_rms_s'] * 1e6:.0f} us rms): rms "
                     f"{fig['fit_rms_s'] * 1e6:.1f} us, within 3 sigma "
                     f"{fig['fit_within_3_sigma'] * 100:.0f} %")
    if "mean_rate_error_rms" in fig:
        lines.append(f"mean rate per orbit error rms {fig['mean_rate_error_rms']:.1e}, max "
                     f"{fig['mean_rate_error_max']:.1e}")
    return lines, fig
