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


class Stage:
    """What one calibration node computes, free of ROS, so that the node (over DDS) and
    ``hipcal solve`` (on a bag, no DDS) run the same code on the same blocks.

    A subclass names its ``inputs`` and ``outputs`` (topics), its ``Config`` dataclass (fields
    made with :func:`option`), and implements :meth:`on_block` (a block of one input ->
    the solutions it completes) and :meth:`on_end` (every input ended -> the rest). Results
    must depend on the data alone: a stage that needs two inputs aligned in data time holds
    blocks until the other input's watermark (or its end) allows, never by arrival order.
    Rejected input is reported through ``report(reason, detail, count)``.
    """

    name: str = ""
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    Config: type = type(None)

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
        """Key figures for /diagnostics."""
        return {}
