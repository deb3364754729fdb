"""Temporal smoothing for video: the One Euro filter (Casiez et al., CHI 2012).

A low-pass filter whose cutoff rises with speed: still faces stop jittering, fast motion
is not smeared. On video, FaceCapture filters the gaze channels by default
(:data:`GAZE_FILTER`); the other channels only when asked. Vectorised over channels,
stepped over frames.
"""

from __future__ import annotations

import math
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
        """Filter a sequence (N, C) at times (N,) in order. A few channels (the gaze's
        four) step in plain floats, ~5× faster than numpy on arrays that small, with the
        same arithmetic and so the same bits as frame-by-frame calls."""
        x = np.asarray(frames, dtype=float)
        if not len(x):
            return x
        if x.ndim != 2 or x.shape[1] > _FEW:
            return np.stack([self(f, float(t)) for f, t in zip(x, times, strict=True)])
        out, rows = [], x.tolist()
        ts = np.asarray(times, dtype=float).tolist()
        start = 0
        if self._x is None or self._t is None or ts[0] <= self._t:
            out.append(self(x[0], ts[0]).tolist())
            start = 1
        assert self._x is not None and self._dx is not None and self._t is not None
        c = self.config
        prev, dprev, t_prev = self._x.tolist(), self._dx.tolist(), self._t
        tau_d = 1.0 / (2.0 * math.pi * c.d_cutoff)
        for row, t in zip(rows[start:], ts[start:], strict=True):
            if t <= t_prev:  # a restart, as __call__ does it
                prev, dprev, t_prev = list(row), [0.0] * len(row), t
                out.append(list(row))
                continue
            dt = t - t_prev
            a_d = 1.0 / (1.0 + tau_d / dt)
            new, dnew = [], []
            for v, p, dp in zip(row, prev, dprev, strict=True):
                d = a_d * ((v - p) / dt) + (1 - a_d) * dp
                a = 1.0 / (1.0 + (1.0 / (2.0 * math.pi * (c.min_cutoff + c.beta * abs(d))))
                           / dt)
                new.append(a * v + (1 - a) * p)
                dnew.append(d)
            prev, dprev, t_prev = new, dnew, t
            out.append(new)
        self._x, self._dx, self._t = np.array(prev), np.array(dprev), t_prev
        return np.array(out)


_FEW = 8
"""Channels up to which :meth:`OneEuro.run` steps in plain floats."""
GAZE_FILTER = OneEuroConfig(min_cutoff=1.5, beta=0.1)
"""FaceCapture's default filter of the gaze channels on video. A fixation's gaze is
single-frame noise around a still value (landmark noise alone puts a single frame's
floor at 7.7°, ``benchmarks/gaze_noise_floor.py``); this filter takes the synthetic
videos of unseen faces from 7.0–7.6° to 5.2–6.2° (``benchmarks/unseen_faces.py``). Its
speed term (beta 0.1 where the generic filter has 0.02) lets fast eye movements through:
with 0.02 the synthetic error fell further (4.8–6.0°) but the agreement with Face
Landmarker's eyeLookDownRight on the shared clips fell from 0.53–0.55 to 0.42–0.48; with
0.1 no eyeLook correlation there falls and eyeLookDownLeft rises from 0.72–0.77 to
0.83–0.88 (docs/accuracy.md has the table)."""
