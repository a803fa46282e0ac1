"""Records of a run in bounded memory: every piece of samples goes to an optional sink (e.g. a
CSV written chunk by chunk) and at most ``keep`` of the latest samples stay in memory.

:func:`neuromech.runner.simulate` appends each compiled chunk's samples (time in s, states,
outputs) to a :class:`Records`; with ``keep=None`` everything is kept (the default of the
Python API), with ``keep=n`` only the last ``n`` samples are kept, so memory
is bounded by ``n`` samples (``n x (states + outputs) x 8`` bytes) whatever the duration.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np

__all__ = ["Records", "Sink"]

#: a sink receives each piece of samples in time order: ``(t [n], X [n x nx], Y [n x ny])``
Sink = Callable[[np.ndarray, np.ndarray, np.ndarray], None]


class Records:
    """Samples of one run in time order (see the module docstring)."""

    def __init__(self, keep: int | None = None, sink: Sink | None = None) -> None:
        if keep is not None and (not isinstance(keep, int) or keep < 2):
            raise ValueError(f"keep must be None or an integer >= 2 (samples), got {keep!r}")
        self.keep, self.sink = keep, sink
        self.pieces: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque()
        self.kept = 0        # samples in ``pieces``
        self.total = 0       # samples appended

    def append(self, t: np.ndarray, X: np.ndarray, Y: np.ndarray) -> None:
        """Add samples (rows); pass them to the sink; drop the oldest beyond ``keep``."""
        if len(t) == 0:
            return
        if self.sink is not None:
            self.sink(t, X, Y)
        self.pieces.append((t, X, Y))
        self.kept += len(t)
        self.total += len(t)
        while self.keep is not None and self.kept - len(self.pieces[0][0]) >= self.keep:
            self.kept -= len(self.pieces.popleft()[0])

    @property
    def truncated(self) -> bool:
        """True when older samples were dropped (only the latest ``keep`` are in memory)."""
        return self.kept < self.total

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, X, Y)`` of the samples kept (at most ``keep``, the latest), copied piece by
        piece into preallocated arrays so that the peak is the kept samples plus one piece."""
        n = min(self.kept, self.keep) if self.keep is not None else self.kept
        t0, X0, Y0 = self.pieces[0]
        t, X, Y = np.empty(n), np.empty((n, X0.shape[1])), np.empty((n, Y0.shape[1]))
        skip, i = self.kept - n, 0
        while self.pieces:
            tc, Xc, Yc = self.pieces.popleft()
            a = min(skip, len(tc))
            skip -= a
            m = len(tc) - a
            t[i:i + m], X[i:i + m], Y[i:i + m] = tc[a:], Xc[a:], Yc[a:]
            i += m
        self.kept = 0
        return t, X, Y
