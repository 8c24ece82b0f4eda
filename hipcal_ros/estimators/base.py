"""What every estimator is built from (numpy only, no ROS): the accumulator protocol, the
base of solution dataclasses, and the orbit segmenter.

An estimator is an accumulator (DESIGN.md): ``add(input, block)`` in O(block) time, memory
bounded by the orbits it must keep, ``solve_orbit(window)`` / ``flush()`` returning frozen
dataclasses with values, formal errors and quality figures. It never sees the truth.

The **orbit segmenter** cuts the inputs into orbits by watermark on data time, never by wall
clock or arrival order (DESIGN.md, streaming rules): orbit N runs from its apogee to the
next; it closes once that end is known and every input's watermark (the latest data time it
has delivered) has passed the end plus a margin, or the input has ended. So samples may
arrive out of order within the margin; a sample that arrives for an orbit already closed is
*late*: counted and returned, for the caller to reject (or to revise by its own rule).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Generic, Protocol, Sequence, TypeVar

import numpy as np

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Solution:
    """Base of every solution dataclass: the orbit it is for and its revision (0 first;
    a later revision of the same orbit supersedes it)."""

    orbit: int
    revision: int = 0


@dataclasses.dataclass(frozen=True)
class OrbitWindow:
    """One orbit of data time, apogee to apogee (UTC POSIX s; None: not known, i.e. before
    the first apogee seen or after the last)."""

    orbit: int
    start_utc_s: float | None
    end_utc_s: float | None

    @property
    def complete(self) -> bool:
        """Both ends known: the data cover a whole orbit (if no input had a gap)."""
        return self.start_utc_s is not None and self.end_utc_s is not None


class Sliceable(Protocol):
    def select(self, index: Any) -> Any: ...

    def __len__(self) -> int: ...


@dataclasses.dataclass
class OrbitData(Generic[T]):
    """The data of one closed orbit: per input, the pieces of blocks that fall in it, in the
    order they arrived."""

    window: OrbitWindow
    pieces: dict[str, list[T]]

    def samples(self, name: str) -> int:
        pieces: list[Any] = list(self.pieces.get(name, []))
        return sum(len(p) for p in pieces)


class Accumulator(Protocol):
    """The protocol of a per-node estimator."""

    def add(self, name: str, block: Any) -> None:
        """Take one block of input ``name`` (O(block))."""

    def solve_orbit(self, data: OrbitData) -> Sequence[Solution]:
        """Solutions of one closed orbit."""

    def flush(self) -> Sequence[Solution]:
        """Solutions still held at end of stream."""


class OrbitSegmenter(Generic[T]):
    """Cuts the blocks of named inputs into orbits by watermark (see the module docstring).

    Parameters
    ----------
    inputs : sequence of str
        Names of the inputs whose watermarks hold an orbit open.
    margin_s : float
        How far past an orbit's end, in data time, every input must be before the orbit
        closes: the out-of-order tolerance, s.
    """

    def __init__(self, inputs: Sequence[str], margin_s: float):
        self.inputs = list(inputs)
        self.margin_s = float(margin_s)
        self.watermark: dict[str, float] = {n: -np.inf for n in self.inputs}
        self.ended: set[str] = set()
        self.boundaries: list[tuple[int, float]] = []   # (orbit, start UTC s), increasing
        self.boundaries_ended = False
        self.late: dict[str, int] = {n: 0 for n in self.inputs}
        self._pending: list[tuple[str, np.ndarray, T]] = []   # orbit not known yet
        self._open: dict[int, dict[str, list[T]]] = {}
        self._closed_through: int | None = None   # every orbit <= this is closed

    # -- input --------------------------------------------------------------------------
    def add_boundary(self, orbit: int, start_utc_s: float) -> None:
        """Orbit ``orbit`` begins at ``start_utc_s`` (an apogee). Boundaries must come in
        increasing order; a repeated one is ignored."""
        if self.boundaries and orbit <= self.boundaries[-1][0]:
            if (orbit, start_utc_s) in self.boundaries:
                return
            raise ValueError(f"orbit boundary {orbit} at {start_utc_s} after orbit "
                             f"{self.boundaries[-1][0]}: boundaries must increase")
        self.boundaries.append((int(orbit), float(start_utc_s)))
        self._assign_pending()

    def end_boundaries(self) -> None:
        """No boundary will follow: data after the last one belong to the last orbit."""
        self.boundaries_ended = True
        self._assign_pending()

    def add(self, name: str, t_utc_s: np.ndarray, block: T) -> T | None:
        """Take a block of input ``name`` whose samples have data times ``t_utc_s``. Returns
        the part of it that is late (falls in an orbit already closed), else None."""
        t = np.asarray(t_utc_s, dtype=float)
        if t.size == 0:
            return None
        if name not in self.watermark:
            raise KeyError(f"unknown input {name!r}; inputs are {self.inputs}")
        late_part = None
        if self._closed_through is not None:
            late = self._orbit_of(t) <= self._closed_through
            if late.any():
                self.late[name] += int(late.sum())
                late_part = block.select(late)  # type: ignore[attr-defined]
                if late.all():
                    return late_part
                block = block.select(~late)  # type: ignore[attr-defined]
                t = t[~late]
        self.watermark[name] = max(self.watermark[name], float(t.max()))
        self._pending.append((name, t, block))
        self._assign_pending()
        return late_part

    def end_input(self, name: str) -> None:
        self.ended.add(name)

    # -- orbits -------------------------------------------------------------------------
    def _orbit_of(self, t: np.ndarray) -> np.ndarray:
        """Orbit number of each time (the one before the first boundary for earlier times)."""
        starts = np.array([s for _, s in self.boundaries])
        numbers = np.array([n for n, _ in self.boundaries])
        k = np.searchsorted(starts, t, side="right") - 1
        return np.where(k >= 0, numbers[np.maximum(k, 0)], numbers[0] - 1)

    def _assign_pending(self) -> None:
        if not self.boundaries:
            return
        last_start = self.boundaries[-1][1]
        keep: list[tuple[str, np.ndarray, T]] = []
        for name, t, block in self._pending:
            # after the last boundary the orbit is known only once no boundary can follow
            settled = np.ones(t.size, bool) if self.boundaries_ended else t < last_start
            if not settled.all():
                keep.append((name, t[~settled], block.select(~settled)))  # type: ignore[attr-defined]
                if not settled.any():
                    continue
                block = block.select(settled)  # type: ignore[attr-defined]
                t = t[settled]
            orbits = self._orbit_of(t)
            for orbit in np.unique(orbits):
                mask = orbits == orbit
                piece = block if mask.all() else block.select(mask)  # type: ignore[attr-defined]
                self._open.setdefault(int(orbit), {}).setdefault(name, []).append(piece)
        self._pending = keep

    def _window(self, orbit: int) -> OrbitWindow:
        """Orbit ``orbit`` runs from its boundary to the next one in the list (orbit numbers
        may skip where the orbit node saw no apogee)."""
        numbers = [n for n, _ in self.boundaries]
        starts = [s for _, s in self.boundaries]
        if orbit < numbers[0]:
            return OrbitWindow(orbit, None, starts[0])
        k = numbers.index(orbit) if orbit in numbers else None
        if k is None:
            return OrbitWindow(orbit, None, None)
        return OrbitWindow(orbit, starts[k], starts[k + 1] if k + 1 < len(starts) else None)

    def _passed(self, utc_s: float) -> bool:
        return all(n in self.ended or self.watermark[n] >= utc_s + self.margin_s
                   for n in self.inputs)

    def ready(self) -> list[OrbitData[T]]:
        """Orbits that can close now, in order (each is returned once)."""
        out: list[OrbitData[T]] = []
        if not self.boundaries:
            return out
        # candidates: the orbit before the first boundary, then one per boundary
        candidates = [self.boundaries[0][0] - 1] + [n for n, _ in self.boundaries]
        for orbit in candidates:
            if self._closed_through is not None and orbit <= self._closed_through:
                continue
            window = self._window(orbit)
            if window.end_utc_s is None or not self._passed(window.end_utc_s):
                break
            pieces = self._open.pop(orbit, {})
            self._closed_through = orbit
            if pieces or window.start_utc_s is not None:
                out.append(OrbitData(window, pieces))
        return out

    def flush(self) -> list[OrbitData[T]]:
        """End of stream: close every orbit still holding data (the last one open-ended)."""
        self.boundaries_ended = True
        self.ended.update(self.inputs)
        if not self.boundaries:
            # no orbit boundary at all: everything is one orbit of unknown number (-1)
            pieces: dict[str, list[T]] = {}
            for name, _t, block in self._pending:
                pieces.setdefault(name, []).append(block)
            self._pending = []
            return [OrbitData(OrbitWindow(-1, None, None), pieces)] if pieces else []
        self._assign_pending()
        out = self.ready()
        for orbit in sorted(self._open):
            out.append(OrbitData(self._window(orbit), self._open.pop(orbit)))
            self._closed_through = orbit
        return out

    def held(self) -> int:
        """Blocks (pieces) held, pending or in open orbits (memory bound checks)."""
        return len(self._pending) + sum(len(v) for o in self._open.values() for v in o.values())


# -- stages: what a calibration node computes, without ROS --------------------------------

def robust_sigma(values: np.ndarray) -> float:
    """The standard deviation of Gaussian ``values`` from their median absolute deviation
    (1.4826 MAD), which outliers and steps barely move."""
    v = np.asarray(values, float)
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def option(default: Any, description: str, *, min_value: float | None = None,
           max_value: float | None = None, choices: Sequence[str] | None = None) -> Any:
    """A field of a stage's config dataclass: its default, meaning and range. The node
    declares each as a ROS parameter (typed, described) and ``hipcal solve`` reads the same
    names from a params file, so both run with one set of values."""
    meta = {"description": description, "min_value": min_value, "max_value": max_value,
            "choices": tuple(choices) if choices else None}
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def config_from(config_class: type, values: dict[str, Any]) -> Any:
    """An instance of ``config_class`` from ``values`` (unknown names ignored), checked
    against each field's range and choices; raises ValueError naming the field."""
    fields = {f.name: f for f in dataclasses.fields(config_class)}
    picked = {k: v for k, v in values.items() if k in fields}
    config = config_class(**picked)
    for name, f in fields.items():
        value = getattr(config, name)
        meta = f.metadata
        if meta.get("choices") and value not in meta["choices"]:
            raise ValueError(f"{name}={value!r}: must be one of {list(meta['choices'])}")
        if meta.get("min_value") is not None and value < meta["min_value"]:
            raise ValueError(f"{name}={value!r}: below {meta['min_value']}")
        if meta.get("max_value") is not None and value > meta["max_value"]:
            raise ValueError(f"{name}={value!r}: above {meta['max_value']}")
    return config


Emitted = tuple  # (output topic, block)

# -- diagnostics thresholds ---------------------------------------------------------------

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclasses.dataclass(frozen=True)
class Limit:
    """A threshold on one figure of :meth:`Stage.status`, read from the stage's config.

    ``below`` / ``above`` name config fields (made with :func:`option`, conventionally
    ``diag_min_<figure>`` / ``diag_max_<figure>``): the figure is out of range when it is
    below ``config.<below>`` or above ``config.<above>``; then the node's /diagnostics level
    is at least ``level`` with the reason ``"<what> <value> <unit> above|below <limit>"``.
    A figure that ``status()`` does not give (not known yet) is not checked. ``scale``
    converts the SI figure into the unit shown in the reason (e.g. 1e3 and "ms").
    """

    figure: str
    what: str
    below: str | None = None
    above: str | None = None
    level: int = WARN
    unit: str = ""
    scale: float = 1.0


def check_limits(limits: Sequence[Limit], config: Any,
                 figures: dict[str, Any]) -> list[tuple[int, str]]:
    """Every limit that ``figures`` break, as (level, reason), worst first; the reasons
    name the figure, its value and the limit (the units of :class:`Limit`)."""
    found: list[tuple[int, str]] = []
    for limit in limits:
        value = figures.get(limit.figure)
        if value is None or isinstance(value, str):
            continue
        value = float(value)
        for field, broken, word in ((limit.below, lambda v, b: v < b, "below"),
                                    (limit.above, lambda v, b: v > b, "above")):
            if field is None:
                continue
            bound = float(getattr(config, field))
            if not np.isfinite(value) or broken(value, bound):
                shown = f"{value * limit.scale:.4g}"
                unit = f" {limit.unit}" if limit.unit else ""
                found.append((limit.level, f"{limit.what} {shown}{unit} {word} "
                              f"{bound * limit.scale:.4g}{unit} ({field})"))
                break
    return sorted(found, key=lambda f: -f[0])


def flow_findings(received: int, rejected: int, input_utc_s: float | None,
                  output_utc_s: float | None, max_rejected_fraction: float,
                  stale_data_s: float) -> list[tuple[int, str]]:
    """The generic checks of every calibration node, as (level, reason): ERROR when more
    than ``max_rejected_fraction`` of the input messages were rejected (``received`` taken,
    ``rejected`` refused); WARN when the inputs' data time (``input_utc_s``, the latest
    stamp received) is more than ``stale_data_s`` past the last solution published
    (``output_utc_s``; None: none yet, measured from the first input instead) — a node
    that takes data but solves nothing. ``stale_data_s`` 0 turns that check off."""
    found: list[tuple[int, str]] = []
    total = received + rejected
    if total and rejected / total > max_rejected_fraction:
        found.append((ERROR, f"{rejected} of {total} input messages rejected "
                      f"({100 * rejected / total:.1f} % > {100 * max_rejected_fraction:.1f} %, "
                      "diag_max_rejected_fraction)"))
    if stale_data_s > 0 and input_utc_s is not None and output_utc_s is not None:
        behind = input_utc_s - output_utc_s
        if behind > stale_data_s:
            found.append((WARN, f"no solution for {behind / 3600:.2f} h of data time "
                          f"(> {stale_data_s / 3600:.2f} h, diag_stale_data_s)"))
    return found


class Stage:
    """What one calibration node computes, free of ROS, so that the node (over DDS) and
    ``hipcal solve`` (on a bag, no DDS) run the same code on the same blocks.

    A subclass names its ``inputs`` and ``outputs`` (topics), its ``Config`` dataclass (fields
    made with :func:`option`), and implements :meth:`on_block` (a block of one input ->
    the solutions it completes) and :meth:`on_end` (every input ended -> the rest). Results
    must depend on the data alone: a stage that needs two inputs aligned in data time holds
    blocks until the other input's watermark (or its end) allows, never by arrival order.
    Rejected input is reported through ``report(reason, detail, count)``.

    Diagnostics thresholds: ``limits`` (a tuple of :class:`Limit`) check figures of
    :meth:`status` against config fields; the node publishes the worst level with the
    reasons on /diagnostics (``nodes/calibration.py``; the generic ``diag_*`` parameters of
    every calibration node, rejected fraction and staleness in data time, are the node's).
    To add one: a config field ``diag_max_x = option(...)``, a figure ``x`` in ``status()``,
    and ``Limit("x", "what x is", above="diag_max_x")`` in ``limits``; then list the field in
    the node's params file.
    """

    name: str = ""
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    Config: type = type(None)
    limits: tuple[Limit, ...] = ()

    def __init__(self, config: Any, report: Any = None):
        self.config = config
        self.rejected: dict[str, int] = {}
        self._report = report

    def reject(self, reason: str, detail: str, count: int = 1) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + count
        if self._report is not None:
            self._report(reason, detail, count)

    def on_block(self, topic: str, block: Any) -> list[Emitted]:
        raise NotImplementedError

    def on_end(self) -> list[Emitted]:
        return []

    def status(self) -> dict[str, Any]:
        """Key figures for /diagnostics (those ``limits`` check: numbers, in SI units)."""
        return {}

    def check(self) -> list[tuple[int, str]]:
        """The limits :meth:`status` breaks now, as (level, reason), worst first."""
        return check_limits(self.limits, self.config, self.status())
