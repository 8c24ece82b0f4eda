"""The pacing clock of playback (no ROS here): data time <-> wall time at a rate, with an
injected ``now()`` as rosbag2's TimeControllerClock has, so that pacing is testable without
sleeping."""
from __future__ import annotations

import time
from typing import Callable


class PacingClock:
    """Maps data time (ns) to wall time (``now()``, s) at ``rate``; rate 0 = as fast as
    possible (nothing is ever early). Pause, seek and a new rate re-anchor the mapping on the
    next message (:meth:`unanchor`)."""

    def __init__(self, rate: float, now: Callable[[], float] = time.monotonic):
        self.rate = rate
        self.now = now
        self.anchor_wall: float | None = None
        self.anchor_data_ns: int | None = None

    @property
    def anchored(self) -> bool:
        return self.anchor_wall is not None

    def anchor(self, data_ns: int) -> None:
        self.anchor_data_ns = data_ns
        self.anchor_wall = self.now()

    def unanchor(self) -> None:
        self.anchor_wall = None

    def set_rate(self, rate: float) -> None:
        self.rate = rate
        self.unanchor()

    def due_in(self, data_ns: int) -> float:
        """Wall seconds until ``data_ns`` is due (<= 0: due now)."""
        if self.rate <= 0 or self.anchor_wall is None or self.anchor_data_ns is None:
            return 0.0
        return (self.anchor_wall + (data_ns - self.anchor_data_ns) * 1e-9 / self.rate
                - self.now())

    def data_now_ns(self) -> int | None:
        """Data time the wall clock stands at (the anchor itself in afap)."""
        if self.anchor_wall is None or self.anchor_data_ns is None:
            return None
        if self.rate <= 0:
            return self.anchor_data_ns
        return int(self.anchor_data_ns + (self.now() - self.anchor_wall) * self.rate * 1e9)


def parse_rate(value: object) -> float:
    """'afap' (or 0) -> 0.0; a positive number -> that factor. Raises ValueError otherwise."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ("afap", "max", "0", ""):
            return 0.0
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"rate must be a positive factor or 'afap', not {value!r}") from None
    if not isinstance(value, (int, float)):
        raise ValueError(f"rate must be a positive factor or 'afap', not {value!r}")
    rate = float(value)
    if not rate >= 0 or rate == float("inf"):
        raise ValueError(f"rate must be a positive factor or 'afap', not {value!r}")
    return rate
