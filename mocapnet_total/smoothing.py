"""Temporal smoothing for video: the One Euro filter (Casiez et al., CHI 2012).

A low-pass filter whose cutoff rises with speed: still faces stop jittering, fast motion
is not smeared. Off by default; vectorised over channels, stepped over frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OneEuroConfig:
    min_cutoff: float = 1.5  # Hz: smoothing of a still signal (lower = smoother)
    beta: float = 0.02  # how fast the cutoff rises with speed (per unit/s)
    d_cutoff: float = 1.0  # Hz: smoothing of the speed estimate


def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
    tau = 1.0 / (2.0 * np.pi * cutoff)
    return 1.0 / (1.0 + tau / dt)


class OneEuro:
    """Stateful One Euro filter over a vector of channels."""

    def __init__(self, config: OneEuroConfig | None = None) -> None:
        self.config = config or OneEuroConfig()
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None
        self._t: float | None = None

    def reset(self) -> None:
        self._x = self._dx = self._t = None

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        """Filter one frame's values ``x`` (C,) taken at time ``t`` seconds."""
        x = np.asarray(x, dtype=float)
        if self._x is None or self._t is None or t <= self._t:
            self._x, self._dx, self._t = x.copy(), np.zeros_like(x), t
            return x.copy()
        c = self.config
        dt = t - self._t
        dx = (x - self._x) / dt
        a_d = _alpha(c.d_cutoff, dt)
        self._dx = a_d * dx + (1 - a_d) * self._dx
        cutoff = c.min_cutoff + c.beta * np.abs(self._dx)
        a = _alpha(cutoff, dt)
        self._x = a * x + (1 - a) * self._x
        self._t = t
        return self._x.copy()

    def run(self, frames: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Filter a sequence (N, C) at times (N,) in order."""
        return np.stack([self(f, float(t)) for f, t in zip(frames, times, strict=True)]) \
            if len(frames) else np.asarray(frames, dtype=float)
