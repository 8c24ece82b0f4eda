"""Accuracy of a solutions bag against the simulator's truth (for `hipcal demo`, benchmarks
and reports; never read by an estimator). Each calibration registers one check with
:func:`check`; a check takes the solutions (topic -> messages, decoded) and the truth
(``sim.truth_reader.Truth``) and returns lines of text and the figures it measured."""
from __future__ import annotations

import pathlib
from typing import Any, Callable

Check = Callable[[dict[str, list[Any]], Any], tuple[list[str], dict[str, float]]]
#: what is registered so far; :func:`checks` first imports every calibration's checks
CHECKS: list[tuple[str, Check]] = []


def check(name: str) -> Callable[[Check], Check]:
    """Register an accuracy check under ``name`` (the one registration point; a
    calibration's ``accuracy`` modules, listed in its plugin.py, call it)."""
    def register(function: Check) -> Check:
        if any(n == name for n, _ in CHECKS):
            raise ValueError(f"accuracy check {name!r} registered twice")
        CHECKS.append((name, function))
        return function
    return register


def checks() -> list[tuple[str, Check]]:
    """Every calibration's accuracy checks (their modules imported here, at first use: no
    import cycle), in calibration name order."""
    from .framework.registry import import_modules
    import_modules("accuracy")
    return list(CHECKS)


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
    for name, function in checks():
        text, values = function(solutions, truth)
        lines += [f"{name}:"] + [f"  {t}" for t in text]
        figures[name] = values
    return lines, figures
