"""Figures of the ``evaluate real`` report (matplotlib, Agg: no display needed).

:func:`nme_cdf` is the paper's Figure 4 (left) for this project: the fraction of faces
whose reprojection NME is at most x, for FaceCapture, the rigid mean face and the rig
fit (with the mean identity, and with identity), pooled over every face and then per
video.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocapnet_total.evaluate.real import GOAL_MEDIAN, METHOD_LABELS, METHODS

COLOURS = {"capture": "#1f77b4", "rigid": "#7f7f7f", "rig_fit_mean": "#ff7f0e",
           "rig_fit": "#2ca02c", "capture_refined": "#9467bd"}
MIN_FACES_PER_PANEL = 10  # sets with fewer faces (the stills) appear only in "all faces"


def _per_face(sets: list[dict], method: str) -> np.ndarray:
    return np.array([v for s in sets if s["faces"] for v in s["nme"][method]["per_face"]])


def nme_cdf(report: dict, path: str | Path) -> Path:
    """Write the cumulative distribution of per-face NME as a PNG; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = report["sets"]
    methods = report.get("methods", METHODS)
    panels = [("all faces", list(sets.values()))]
    panels += [(name, [s]) for name, s in sets.items() if s["faces"] >= MIN_FACES_PER_PANEL]
    every = np.concatenate([_per_face(p, m) for _, p in panels[:1] for m in methods])
    x_max = float(np.percentile(every, 99)) * 1.15 if len(every) else 0.2
    x_max = max(x_max, GOAL_MEDIAN * 1.5)
    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.6 * cols, 4.0 * rows), squeeze=False,
                             sharey=True)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (title, members) in zip(axes.flat[:len(panels)], panels, strict=True):
        n = 0
        for m in methods:
            v = np.sort(_per_face(members, m))
            n = len(v)
            if not n:
                continue
            y = np.arange(1, n + 1) / n
            ax.step(np.r_[0.0, v], np.r_[0.0, y], where="post", color=COLOURS[m], lw=1.8,
                    label=f"{METHOD_LABELS[m]} (median {np.median(v):.3f})")
        ax.axvline(GOAL_MEDIAN, color="#d62728", ls="--", lw=1)
        ax.axhline(0.5, color="#bbbbbb", ls=":", lw=1)
        ax.set_xlim(0, x_max)
        ax.set_ylim(0, 1.01)
        ax.set_title(f"{title} ({n} faces)", fontsize=10)
        ax.set_xlabel("reprojection NME (mean error / d_outer)")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7.5, framealpha=0.9)
    for row in axes:
        row[0].set_ylabel("fraction of faces with NME ≤ x")
    fig.suptitle("2D landmarks → 3D → reprojection → Procrustes (dashed: goal median "
                 f"{GOAL_MEDIAN})", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def write_plots(report: dict, folder: str | Path) -> list[Path]:
    """Every figure of the report into ``folder``; returns the files written."""
    return [nme_cdf(report, Path(folder) / "real_nme_cdf.png")]


__all__ = ["nme_cdf", "write_plots"]
