"""Held-out synthetic faces: head pose, gaze and channel errors against ground truth.

Faces come from the sample engine with a seed no model was trained on (so identities are
unseen), at fixed detector noise levels (fractions of d_outer). The baseline is
``cv2.solvePnP`` (SQPnP) of the same 2D points with the rig's 68-point mean face, the
classic geometric answer. Head-pose error is the angle of R_predᵀ·R_true; gaze error
the angle between predicted and true gaze vectors; channel errors are absolute degrees.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from mocapnet_total.camera import CAMERA_FROM_BVH
from mocapnet_total.errors import InputError, check_count, shown
from mocapnet_total.face.capture import FaceCapture, RefineFor
from mocapnet_total.face.channels import BY_NAME, REGIONS
from mocapnet_total.face.ensemble import Precision
from mocapnet_total.face.head_pose import neck1_from_head_rotation
from mocapnet_total.face.rig import load_rig
from mocapnet_total.face.sampling import REGION_POINTS, SampleConfig, Samples, generate
from mocapnet_total.geometry import rotation_angle, vector_angle
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD

EVAL_SEED = 777_777
NOISE_LEVELS = (0.0, 0.01, 0.015, 0.02, 0.04)
YAW_BINS = ((0, 15), (15, 30), (30, 45), (45, 60))


def pnp_head_rotation(samples: Samples, visible: np.ndarray | None = None) -> np.ndarray:
    """The baseline: SQPnP of each face's visible IBUG points with the mean face."""
    rig = load_rig()
    model = ((rig.points[:68] - rig.head_origin) @ CAMERA_FROM_BVH.T / 100.0).astype(np.float64)
    out = np.empty((len(samples), 3, 3))
    for i in range(len(samples)):
        idx = np.arange(68) if visible is None else np.flatnonzero(visible[i, :68])
        fx, fy, cx, cy = samples.camera[i].astype(float)
        k = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        ok, rvec, _ = cv2.solvePnP(model[idx], samples.points[i, idx, :2].astype(np.float64),
                                   k, None, flags=cv2.SOLVEPNP_SQPNP)
        out[i] = cv2.Rodrigues(rvec)[0] if ok else np.eye(3)
    return out


def _config(noise: float) -> SampleConfig:
    return SampleConfig(yaw=(-60, 60), pitch=(-30, 30), roll=(-20, 20), noise=(noise, noise),
                        point_dropout=0.0, region_occlusion=0.0)


def _run(fc: FaceCapture, s: Samples) -> tuple[object, float]:
    """FaceCapture on each sample with its own camera; frames are independent stills."""
    fc.reset()
    start = time.perf_counter()
    out = []
    sizes = np.unique(np.c_[s.image_size, s.camera], axis=0)
    order = np.empty(len(s), dtype=int)
    pos = 0
    for row in sizes:  # one batch per camera, then back to sample order
        idx = np.flatnonzero((np.c_[s.image_size, s.camera] == row).all(axis=1))
        out.append(fc.process_batch(s.points[idx].astype(float), tuple(row[:2]), tuple(row[2:])))
        order[idx] = np.arange(pos, pos + len(idx))
        pos += len(idx)
    elapsed = time.perf_counter() - start
    cat = {k: np.concatenate([getattr(b, k) for b in out])[order]
           for k in ("values", "head_rotation", "head_translation")}
    gaze = {side: np.concatenate([b.gaze[side] for b in out])[order] for side in ("right", "left")}
    regions = {r: np.concatenate([b.regions[r] for b in out])[order] for r in out[0].regions}
    return {"names": out[0].channel_names, **cat, "gaze": gaze, "regions": regions}, elapsed


def evaluate_synthetic(n: int = 2000, fc: FaceCapture | None = None, refine: int = 0,
                       refine_for: RefineFor = "pose",
                       noise_levels: tuple[float, ...] = NOISE_LEVELS,
                       plots: str | Path | None = None,
                       precision: Precision | Literal["auto"] = "auto") -> dict:
    """The report: per noise level, errors of FaceCapture and of the PnP baseline.

    Per level: means and medians, the same split by |yaw| bin (``by_yaw``), the mean
    absolute error of every estimated face channel (``channel_mae_deg``, the neck1
    angles from the true head rotation) and each face's head-pose, solvePnP and gaze
    error (``per_face``, for the cumulative curves). ``plots``: a folder for the PNGs of
    :func:`mocapnet_total.evaluate.plots.write_synthetic_plots` (listed under "plots").
    """
    check_count("n", n)
    if not all(0 <= x < float("inf") for x in noise_levels):
        raise InputError(f"noise levels must be finite and ≥ 0, got {shown(noise_levels)}")
    fc = fc or FaceCapture(policy="neutral", refine=refine, refine_for=refine_for,
                           precision=precision)
    # Frames here are unrelated stills: give each its own camera batch, no holding.
    report: dict = {"n": n, "seed": EVAL_SEED, "yaw": [-60, 60], "pitch": [-30, 30],
                    "refine": fc.refine, "refine_for": fc.refine_for,
                    "precision": fc.precision, "noise_levels": {}}
    for noise in noise_levels:
        s = generate(n, seed=EVAL_SEED, config=_config(noise))
        r, seconds = _run(fc, s)
        names = list(r["names"])
        head = rotation_angle(r["head_rotation"], s.head_rotation.astype(float))
        pnp = rotation_angle(pnp_head_rotation(s), s.head_rotation.astype(float))
        gaze_r = vector_angle(r["gaze"]["right"], s.gaze[:, 0])
        gaze_l = vector_angle(r["gaze"]["left"], s.gaze[:, 1])
        truth = {c: s.values[:, i] for i, c in enumerate(s.channel_names)}
        neck = neck1_from_head_rotation(s.head_rotation.astype(float))
        truth.update({f"neck1_{a}rotation": neck[:, k] for k, a in enumerate("ZXY")})
        abs_err = {c: np.abs(r["values"][:, names.index(c)] - truth[c])
                   for c in names if c in truth and BY_NAME[c].estimated}
        mae = {c: float(e.mean()) for c, e in abs_err.items()}
        gaze = (gaze_r + gaze_l) / 2.0
        yaw = np.abs(np.degrees(np.arcsin(np.clip(-s.head_rotation[:, 2, 0], -1, 1))))
        by_yaw = {}
        for k, (a, b) in enumerate(YAW_BINS):
            last = k == len(YAW_BINS) - 1
            sel = (yaw >= a) & ((yaw <= b) if last else (yaw < b))
            if sel.any():
                by_yaw[f"{a}-{b}"] = {
                    "faces": int(sel.sum()), "head_deg_mean": float(head[sel].mean()),
                    "pnp_head_deg_mean": float(pnp[sel].mean()),
                    "gaze_deg_mean": float(gaze[sel].mean()),
                    "jaw_open_deg_mean": float(abs_err["jaw_Xrotation"][sel].mean())}
        report["noise_levels"][f"{noise:.3f}"] = {
            "head_deg_mean": float(head.mean()), "head_deg_median": float(np.median(head)),
            "pnp_head_deg_mean": float(pnp.mean()),
            "pnp_head_deg_median": float(np.median(pnp)),
            "gaze_deg_mean": float(np.r_[gaze_r, gaze_l].mean()),
            "jaw_open_deg_mean": mae.get("jaw_Xrotation"),
            "translation_mm_mean": float(np.linalg.norm(
                r["head_translation"] - s.head_translation, axis=1).mean() * 1000),
            "channel_mae_deg": {k: round(v, 3) for k, v in mae.items()},
            "gaze_deg_median": float(np.median(gaze)),
            "by_yaw": by_yaw,
            "seconds_per_face": seconds / n,  # one camera per face: not a throughput
            "per_face": {"head_deg": np.round(head, 3).tolist(),
                         "pnp_head_deg": np.round(pnp, 3).tolist(),
                         "gaze_deg": np.round(gaze, 3).tolist()},
        }
    report["occlusion"] = _occlusion(fc, n)
    if plots is not None:
        from mocapnet_total.evaluate.plots import write_synthetic_plots

        report["plots"] = [str(p) for p in write_synthetic_plots(report, plots)]
    return report


def _occlusion(fc: FaceCapture, n: int) -> dict:
    """Each region masked in turn: the others' channels must not change at all."""
    s = generate(n, seed=EVAL_SEED + 1, config=_config(0.015))
    full, _ = _run(fc, s)
    out = {}
    for region, pts in REGION_POINTS.items():
        masked = s.points.copy()
        masked[:, pts, 2] = 0.0
        sm = Samples(masked, s.clean, s.values, s.channel_names, s.head_rotation,
                     s.head_translation, s.gaze, s.identity, s.camera, s.image_size, s.noise)
        part, _ = _run(fc, sm)
        names = list(full["names"])
        other = [i for i, c in enumerate(names) if _region_of(c) not in (region, "head")]
        visible = masked[..., 2] >= OCCLUSION_THRESHOLD
        head = rotation_angle(part["head_rotation"], s.head_rotation.astype(float))
        pnp = rotation_angle(pnp_head_rotation(sm, visible), s.head_rotation.astype(float))
        out[region] = {
            "other_regions_max_change": float(np.abs(part["values"][:, other]
                                                     - full["values"][:, other]).max()),
            "head_deg_mean": float(head.mean()), "pnp_head_deg_mean": float(pnp.mean()),
        }
    return out


def _region_of(channel: str) -> str:
    return BY_NAME[channel].region


REFERENCE_NOISE = 0.015
"""The noise level of the README's goals and of the model cards' held-out R²."""


def reference_level(report: dict) -> str:
    """The report's key for the reference noise level (or its first level)."""
    levels = list(report["noise_levels"])
    return next((k for k in levels if abs(float(k) - REFERENCE_NOISE) < 1e-9), levels[0])


def markdown(report: dict) -> str:
    levels = report["noise_levels"]
    rows = [f"{report['n']} unseen faces (identities never seen in training) per level, "
            f"yaw ±60°, pitch ±30°; refine = {report.get('refine', 0)}"
            + (f" (for the {report.get('refine_for')})" if report.get("refine") else ""), "",
            "| noise (d_outer) | head pose mean (°) | solvePnP mean (°) | gaze mean (°) | "
            "jaw open MAE (°) | translation (mm) | faces/s |", "|---|---|---|---|---|---|---|"]
    for level, r in levels.items():
        rows.append(f"| {float(level):.1%} | {r['head_deg_mean']:.2f} | "
                    f"{r['pnp_head_deg_mean']:.2f} | {r['gaze_deg_mean']:.2f} | "
                    f"{r['jaw_open_deg_mean']:.2f} | {r['translation_mm_mean']:.1f} | "
                    f"{1.0 / r['seconds_per_face']:.0f} |")
    ref = reference_level(report)
    rows += ["", f"By head yaw, noise {float(ref):.1%} of d_outer:", "",
             r"| \|yaw\| (°) | faces | head pose mean (°) | solvePnP mean (°) | "
             "gaze mean (°) | jaw open MAE (°) |", "|---|---|---|---|---|---|"]
    for b, r in levels[ref]["by_yaw"].items():
        rows.append(f"| {b.replace('-', '–')} | {r['faces']} | {r['head_deg_mean']:.2f} | "
                    f"{r['pnp_head_deg_mean']:.2f} | {r['gaze_deg_mean']:.2f} | "
                    f"{r['jaw_open_deg_mean']:.2f} |")
    bins = list(dict.fromkeys(b for r in levels.values() for b in r["by_yaw"]))
    rows += ["", "Head pose mean error (°) by head yaw and noise, ours / solvePnP:", "",
             r"| \|yaw\| (°) | " + " | ".join(f"{float(k):.1%}" for k in levels) + " |",
             "|---|" + "---|" * len(levels)]
    for b in bins:
        cells = [f"{r['by_yaw'][b]['head_deg_mean']:.2f} / "
                 f"{r['by_yaw'][b]['pnp_head_deg_mean']:.2f}" if b in r["by_yaw"] else "–"
                 for r in levels.values()]
        rows.append(f"| {b.replace('-', '–')} | " + " | ".join(cells) + " |")
    channels = list(dict.fromkeys(c for r in levels.values() for c in r["channel_mae_deg"]))
    channels.sort(key=lambda c: REGIONS.index(_region_of(c)))  # stable: rig order within
    rows += ["", "Mean absolute error per channel (°):", "",
             "| region | channel | " + " | ".join(f"{float(k):.1%}" for k in levels) + " |",
             "|---|---|" + "---|" * len(levels)]
    for c in channels:
        cells = [f"{r['channel_mae_deg'][c]:.2f}" if c in r["channel_mae_deg"] else "–"
                 for r in levels.values()]
        rows.append(f"| {_region_of(c)} | `{c}` | " + " | ".join(cells) + " |")
    rows += ["", "| masked region | other regions' largest change | head pose mean (°) | "
             "solvePnP mean (°) |", "|---|---|---|---|"]
    for region, r in report["occlusion"].items():
        rows.append(f"| {region} | {r['other_regions_max_change']:g} | "
                    f"{r['head_deg_mean']:.2f} | {r['pnp_head_deg_mean']:.2f} |")
    if report.get("plots"):
        rows += ["", "Plots: " + ", ".join(report["plots"])]
    return "\n".join(rows)
