"""Accuracy of a solutions bag against the simulator's truth (for `hipcal demo`, benchmarks
and reports; never read by an estimator). Each calibration registers one check with
:func:`check`; a check takes the solutions (topic -> messages, decoded) and the truth
(``sim.truth_reader.Truth``) and returns lines of text and the figures it measured."""
from __future__ import annotations

import pathlib
from typing import Any, Callable

import numpy as np

Check = Callable[[dict[str, list[Any]], Any], tuple[list[str], dict[str, float]]]
CHECKS: list[tuple[str, Check]] = []


def check(name: str) -> Callable[[Check], Check]:
    """Register an accuracy check under ``name`` (the one registration point)."""
    def register(function: Check) -> Check:
        CHECKS.append((name, function))
        return function
    return register


def read_solutions(bag) -> dict[str, list[Any]]:
    """Every /hipcal/ message of a solutions bag, decoded with the installed types."""
    from .bag import BagReader
    out: dict[str, list[Any]] = {}
    reader = BagReader(bag)
    topics = [t for t in reader.topics if t.startswith("/hipcal/")]
    for raw, msg in reader.decoded(topics):
        out.setdefault(raw.topic, []).append(msg)
    return out


def evaluate(solutions_bag, truth_dir) -> tuple[list[str], dict[str, dict[str, float]]]:
    """Run every registered check; (report lines, figures by check)."""
    from .sim.truth_reader import load_truth
    solutions = read_solutions(pathlib.Path(solutions_bag))
    truth = load_truth(truth_dir)
    lines: list[str] = []
    figures: dict[str, dict[str, float]] = {}
    for name, function in CHECKS:
        text, values = function(solutions, truth)
        lines += [f"{name}:"] + [f"  {t}" for t in text]
        figures[name] = values
    return lines, figures


def _nearest_errors(estimated: np.ndarray, true: np.ndarray) -> np.ndarray:
    if not estimated.size or not true.size:
        return np.zeros(0)
    return np.array([np.min(np.abs(true - e)) for e in estimated])


@check("orbit events")
def orbit_events(solutions, truth):
    events = solutions.get("/hipcal/orbit/events", [])
    t = truth.orbit_events
    lines, figures = [], {}
    for kind in ("apogee", "perigee", "eclipse_entry", "eclipse_exit"):
        est = np.array([e.utc_s for e in events if e.kind == kind])
        true = np.array([u for k, u in zip(t.kind, t.utc_s) if k == kind])
        err = _nearest_errors(est, true)
        if err.size:
            figures[f"{kind}_max_error_s"] = float(err.max())
            lines.append(f"{kind}: {est.size} found ({true.size} in the truth), time error "
                         f"max {err.max():.3f} s, rms {np.sqrt(np.mean(err ** 2)):.3f} s")
        else:
            lines.append(f"{kind}: {est.size} found ({true.size} in the truth)")
    orbits = t.orbits
    starts = np.asarray(orbits.get("apogee_utc_s", []), dtype=float)
    ex = []
    for e in events:
        if e.kind == "apogee" and e.period_s > 0 and starts.size:
            k = int(np.argmin(np.abs(starts - (e.utc_s - e.period_s))))
            ex.append((e.exposure_factor, float(orbits["exposure_factor"][k]),
                       e.eclipse_s, float(orbits["eclipse_s"][k])))
    if ex:
        arr = np.array(ex)
        figures["exposure_factor_max_rel_error"] = float(np.max(np.abs(arr[:, 0] / arr[:, 1] - 1)))
        lines.append(f"eq. 8.1 over {len(ex)} complete orbit(s): E_x relative error max "
                     f"{figures['exposure_factor_max_rel_error']:.1e}, T_ecl error max "
                     f"{np.max(np.abs(arr[:, 2] - arr[:, 3])):.1f} s (truth on a 10 s grid)")
    return lines, figures


from . import (
    accuracy_clock,  # noqa: E402,F401  (registers the clock check)
    accuracy_timetag,  # noqa: E402,F401  (registers the time tagging check)
)
