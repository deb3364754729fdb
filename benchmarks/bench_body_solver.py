#!/usr/bin/env python
"""Measure the built-in body + hands solver (``mocapnet_total.body_bridge.solver``).

    python benchmarks/bench_body_solver.py [--cache DIR] [--synthetic N]

Prints four tables:

1. **Synthetic round trip**: random poses of the default armature (known rotations,
   :mod:`mocapnet_total.body_bridge.synthetic`) turned into MediaPipe-like landmarks,
   solved, and the solution's bone directions compared with the truth (degrees).
2. **Hands over the face** on WolfgangLanger_Pexels.mp4: frames where a hand was found,
   where its dilated hull covers face points, and how often each face region loses
   points, for Holistic alone and with the stand-alone Hands graph filling in.
3. **Real video** (WolfgangLanger_Pexels.mp4, single_face.mp4 — head-and-shoulders):
   (a) 2D reprojection error: FK of the solved BVH, projected two ways — ``pinhole``:
   the default camera (f = larger image side, centred) with the solver's own root
   position, nothing fitted; ``fit``: a weak-perspective camera fitted per frame (scale
   + 2D translation, least squares over the seen body and hand points) to the FK
   points' camera x, y — against the detected 2D landmarks, as mean pixel error / the
   frame's detected shoulder width. Body joints are the mapped pose landmarks (shoulders,
   elbows, wrists, hips, knees, ankles, foot tips) with visibility >= 0.5 ("seen"); hand
   joints are the 21 hand landmarks where a hand was found; "fingers" fits a separate
   scale + translation per hand (articulation only) and divides by the hand's wrist →
   middle-MCP length. (b) Bone-direction error (degrees) between each solved bone in
   the FK and the same bone in MediaPipe's world landmarks (hands: the hand
   landmarks' pixel + depth directions), over the frames the solver drove it from the
   landmarks.
4. **Timing**: the solver on a whole video in one call, and frame by frame.

Holistic runs once per video (tracking mode) and is cached as ``.npz`` in ``--cache``.
Timings on a shared 2-core machine that is also training models are noisy.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mocapnet_total.armature import default_armature  # noqa: E402
from mocapnet_total.body_bridge.solver import BodySolver  # noqa: E402
from mocapnet_total.body_bridge.synthetic import (  # noqa: E402
    POSE_LANDMARK_JOINTS,
    bone_directions,
    hand_landmark_joints,
    joint_points,
    random_body_pose,
    synthetic_landmarks,
)
from mocapnet_total.camera import CAMERA_FROM_BVH, Camera, default_camera  # noqa: E402
from mocapnet_total.mediapipe_map import face478_to_face70  # noqa: E402
from mocapnet_total.sources.holistic import HolisticTrack, hand_occlusion_mask  # noqa: E402

SHARED = Path(os.environ.get("MOCAPNET_TOTAL_SHARED", REPO.parent / "shared")) / "data"
VIDEOS = ("WolfgangLanger_Pexels.mp4", "single_face.mp4")
BODY_LANDMARKS = (11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28, 31, 32)
REGIONS = {
    "right eye": [*range(17, 22), *range(36, 42), 68],
    "left eye": [*range(22, 27), *range(42, 48), 69],
    "mouth": list(range(48, 68)),
}
CONFIGS = {  # name -> BodySolver keywords
    "neutral+reach": {"unseen": "neutral", "reach": True},
    "neutral": {"unseen": "neutral", "reach": False},
    "mediapipe+reach": {"unseen": "mediapipe", "reach": True},
    "mediapipe": {"unseen": "mediapipe", "reach": False},
}


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-12)
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1.0, 1.0)))


def track_for(video: Path, cache: Path, raw: bool) -> HolisticTrack:
    out = cache / f"{video.stem}{'_raw' if raw else ''}.npz"
    if not out.exists():
        sys.path.insert(0, str(REPO / "scripts"))
        from extract_holistic import extract  # type: ignore[import-not-found]

        track, _ = extract(video, raw=raw)
        track.save(str(out))
    return HolisticTrack.load(str(out))


# -- 1. synthetic ------------------------------------------------------------------------

def synthetic_table(n: int) -> None:
    arm = default_armature()
    rng = np.random.default_rng(0)
    rows = random_body_pose(n, rng)
    rows[:, arm.channel_index("hip_Zposition")] = -300.0
    cam = Camera(1000.0, 1000.0, 640.0, 360.0)
    lm = synthetic_landmarks(rows, camera=cam)
    truth = bone_directions(rows)
    groups = {
        "arms, legs, feet": ["lShldr", "rShldr", "lForeArm", "rForeArm", "lThigh", "rThigh",
                             "lShin", "rShin", "lFoot", "rFoot"],
        "hand frames": ["lHand", "rHand"],
        "finger phalanges": [k for k in truth if k.startswith(("finger", "lthumb", "rthumb"))],
        "metacarpals": [k for k in truth if k.startswith("metacarpal")],
        "hip + shoulder lines": ["hip_line", "shoulder_line"],
        "spine (2 joints, split)": ["spine"],
        "neck": ["neck"],
    }
    print(f"\n1. Synthetic round trip: {n} random poses (metacarpals within ±4°, spine ±20°"
          " per axis, limbs up to ±80°), bone direction error in degrees")
    print(f"{'bones':26s} {'reach off: mean':>16s} {'max':>8s} {'reach on: mean':>16s} "
          f"{'max':>8s}")
    errs = {}
    for reach in (False, True):
        sol = BodySolver(reach=reach, camera=cam).solve(
            lm["pose_world"], lm["pose"], lm["left_hand"], lm["right_hand"])
        got = bone_directions(sol.rows)
        errs[reach] = {k: _angle(truth[k], got[k]) for k in truth}
        if reach:
            wrist = joint_points(sol.rows, ["lHand", "rHand"])
            pc = wrist / 100.0 @ CAMERA_FROM_BVH
            uv = np.stack([cam.fx * pc[..., 0] / pc[..., 2] + cam.cx,
                           cam.fy * pc[..., 1] / pc[..., 2] + cam.cy], -1)
            wrist_px = np.linalg.norm(uv - lm["pose"][:, [15, 16], :2], axis=-1)
    for label, names in groups.items():
        cells = []
        for reach in (False, True):
            e = np.concatenate([errs[reach][k] for k in names])
            cells += [f"{e.mean():16.4f}", f"{e.max():8.3f}"]
        print(f"{label:26s} {' '.join(cells)}")
    print(f"reach on: wrists land {wrist_px.mean():.3f} px (max {wrist_px.max():.3f}) from "
          "their 2D landmark")


# -- 2. occlusion ------------------------------------------------------------------------

def occlusion_table(tracks: dict[str, HolisticTrack]) -> None:
    print("\n2. Hands over the face, WolfgangLanger_Pexels.mp4 (472 frames): frames with "
          "points hidden (any / > 15 % of the region)")
    print(f"{'hands from':22s} {'dilate':>6s} {'hand':>5s} {'over face':>9s} "
          + " ".join(f"{r:>15s}" for r in REGIONS) + f" {'pts/frame':>9s}")
    for label, track in tracks.items():
        face = face478_to_face70(track.face478)
        for dilate in (0.0, 0.25, 0.5):
            hidden = np.zeros((track.n_frames, 70), dtype=bool)
            has = np.zeros(track.n_frames, dtype=bool)
            for i in range(track.n_frames):
                hands = [h for h in (track.left_hand[i], track.right_hand[i])
                         if np.isfinite(h[0, 0])]
                has[i] = bool(hands)
                hidden[i] = hand_occlusion_mask(face[i, :, :2], hands, dilate)
            over = hidden.any(1)
            cells = []
            for idx in REGIONS.values():
                frac = hidden[:, idx].mean(1)
                cells.append(f"{int((frac > 0).sum()):>7d} / {int((frac > 0.15).sum()):<5d}")
            per = hidden[over].sum(1).mean() if over.any() else 0.0
            print(f"{label:22s} {dilate:6.2f} {int(has.sum()):5d} {int(over.sum()):9d} "
                  + " ".join(cells) + f" {per:9.1f}")


# -- 3. real video -------------------------------------------------------------------------

def _project(points: np.ndarray, cam: Camera) -> np.ndarray:
    pc = points / 100.0 @ CAMERA_FROM_BVH
    return np.stack([cam.fx * pc[..., 0] / pc[..., 2] + cam.cx,
                     cam.fy * pc[..., 1] / pc[..., 2] + cam.cy], -1)


def _fit_weak(src: np.ndarray, dst: np.ndarray, use: np.ndarray) -> np.ndarray:
    """src (F, P, 2) mapped by a per-frame scale + translation fitted to dst where use."""
    w = use.astype(float)[..., None]
    cnt = np.maximum(w.sum(1, keepdims=True), 1.0)
    ms = (np.nan_to_num(src) * w).sum(1, keepdims=True) / cnt
    md = (np.nan_to_num(dst) * w).sum(1, keepdims=True) / cnt
    a, b = (np.nan_to_num(src) - ms) * w, (np.nan_to_num(dst) - md) * w
    s = (a * b).sum((1, 2)) / np.maximum((a * a).sum((1, 2)), 1e-12)
    return md + s[:, None, None] * (src - ms)


def _err(pred: np.ndarray, dst: np.ndarray, mask: np.ndarray, norm: np.ndarray, lo: int,
         hi: int) -> str:
    """Mean error / norm over the masked points lo:hi [median over frames]."""
    e = np.linalg.norm(pred[:, lo:hi] - dst[:, lo:hi], axis=-1) / norm[:, None]
    m = mask[:, lo:hi] & np.isfinite(e)
    if not m.any():
        return "—"
    frames = m.any(1)
    per_frame = (np.where(m, e, 0.0).sum(1)[frames] / m.sum(1)[frames])
    return f"{e[m].mean():.3f} [{np.median(per_frame):.3f}]"


def video_tables(tracks: dict[str, HolisticTrack]) -> dict[str, dict[str, float]]:
    arm = default_armature()
    body_names = [POSE_LANDMARK_JOINTS[k] for k in BODY_LANDMARKS]
    hand_names = {s: hand_landmark_joints(s) for s in "lr"}
    timing: dict[str, dict[str, float]] = {}
    print("\n3a. 2D reprojection error / detected shoulder width (mean over points; "
          "median over frames in brackets)")
    print(f"{'video':26s} {'solver':16s} {'body seen pinhole':>18s} {'body seen fit':>14s} "
          f"{'hand pinhole':>14s} {'hand fit':>14s} {'fingers/hand':>12s} "
          f"{'arms all fit':>14s} {'legs all fit':>14s}")
    bone_rows = []
    for video, track in tracks.items():
        cam = default_camera(track.image_size)
        shoulder = np.linalg.norm(track.pose[:, 11, :2] - track.pose[:, 12, :2], axis=-1)
        for config, kw in CONFIGS.items():
            solver = BodySolver(**kw)
            start = time.perf_counter()
            sol = solver.solve_track(track)
            spent = time.perf_counter() - start
            if config == "neutral+reach":
                timing[video] = {"batch_ms": 1000.0 * spent / track.n_frames}
            fk = arm.forward_kinematics(sol.rows, return_rotations=True)
            body = joint_points(sol.rows, body_names, arm, fk)
            hands3d = {s: joint_points(sol.rows, hand_names[s], arm, fk) for s in "lr"}
            det_body = track.pose[:, BODY_LANDMARKS, :2]
            seen = track.pose[:, BODY_LANDMARKS, 3] >= 0.5
            det_hand = np.concatenate([track.left_hand[..., :2], track.right_hand[..., :2]], 1)
            has_hand = np.isfinite(det_hand).all(-1)
            pts3d = np.concatenate([body, hands3d["l"], hands3d["r"]], 1)
            det = np.concatenate([det_body, det_hand], 1)
            use = np.concatenate([seen, has_hand], 1)
            pin = _project(pts3d, cam)
            cam_xy = pts3d / 100.0 @ CAMERA_FROM_BVH
            fit = _fit_weak(cam_xy[..., :2], det, use)
            # every mapped body landmark, seen or not (MediaPipe's guesses), own fit
            fit_all = _fit_weak(body / 100.0 @ CAMERA_FROM_BVH[:, :2],
                                det_body, np.isfinite(det_body).all(-1))
            nb = len(BODY_LANDMARKS)
            n_arm = 6  # BODY_LANDMARKS[:6] are shoulders, elbows, wrists
            all_body = np.isfinite(det_body).all(-1)
            print(f"{video:26s} {config:16s} "
                  f"{_err(pin, det, use, shoulder, 0, nb):>18s} "
                  f"{_err(fit, det, use, shoulder, 0, nb):>14s} "
                  f"{_err(pin, det, use, shoulder, nb, nb + 42):>14s} "
                  f"{_err(fit, det, use, shoulder, nb, nb + 42):>14s} ", end="")

            # fingers: per-hand scale + translation
            fing = []
            for s, det_h in (("l", track.left_hand), ("r", track.right_hand)):
                ok = np.isfinite(det_h[:, 0, 0])
                if not ok.any():
                    continue
                xy = hands3d[s][ok] / 100.0 @ CAMERA_FROM_BVH[:, :2]
                f = _fit_weak(xy, det_h[ok, :, :2], np.ones(xy.shape[:2], dtype=bool))
                size = np.linalg.norm(det_h[ok, 9, :2] - det_h[ok, 0, :2], axis=-1)
                fing.append(np.linalg.norm(f - det_h[ok, :, :2], axis=-1) / size[:, None])
            fingers = f"{np.concatenate(fing).mean():.3f}" if fing else "—"
            print(f"{fingers:>12s} "
                  f"{_err(fit_all, det_body, all_body, shoulder, 0, n_arm):>14s} "
                  f"{_err(fit_all, det_body, all_body, shoulder, n_arm, nb):>14s}")
            if config in ("neutral+reach", "neutral"):
                bone_rows.append((video, config, _bone_errors(sol, track, arm, fk)))
    print("\n3b. Bone direction error (degrees) against MediaPipe's world landmarks (fingers:"
          " hand landmarks), mean [max] over frames the bone was solved from landmarks"
          " (n = frames)")
    print("    (* different point pairs: the neck joint sits off the shoulder line and the "
          "head joint off the ears, so not 0 by design;\n     bones the solver copies from "
          "MediaPipe read 0 unless reach moved them, or they were not solved: n = 0)")
    for video, config, errs in bone_rows:
        print(f"{video} / {config}")
        for name, (e, n) in errs.items():
            text = f"{e.mean():6.2f} [{e.max():6.2f}]" if n else "     —"
            print(f"    {name:48s} {text}  n={n}")
    return timing


def _bone_errors(sol, track: HolisticTrack, arm, fk) -> dict[str, tuple[np.ndarray, int]]:
    mp2bvh = np.diag([1.0, -1.0, -1.0])
    world = track.pose_world[..., :3] @ mp2bvh
    names = sorted({*POSE_LANDMARK_JOINTS.values(), "neck", "head", "lThigh", "rThigh",
                    *hand_landmark_joints("l"), *hand_landmark_joints("r")})
    pts = joint_points(sol.rows, names, arm, fk)
    at = {n: pts[:, k] for k, n in enumerate(names)}
    out: dict[str, tuple[np.ndarray, int]] = {}

    def add(label: str, pred: np.ndarray, obs: np.ndarray, mask: np.ndarray) -> None:
        mask = mask & sol.valid & np.isfinite(obs).all(-1)
        out[label] = (_angle(pred[mask], obs[mask]), int(mask.sum()))

    solved = sol.solved
    for s, (sh, el, wr) in (("l", (11, 13, 15)), ("r", (12, 14, 16))):
        add(f"{s}Shldr (upper arm)", at[f"{s}ForeArm"] - at[f"{s}Shldr"],
            world[:, el] - world[:, sh], solved[f"{s}Shldr"])
        add(f"{s}ForeArm", at[f"{s}Hand"] - at[f"{s}ForeArm"], world[:, wr] - world[:, el],
            solved[f"{s}ForeArm"])
    add("shoulder line", at["lShldr"] - at["rShldr"], world[:, 11] - world[:, 12],
        sol.valid)
    add("hip line", at["lThigh"] - at["rThigh"], world[:, 23] - world[:, 24], solved["hip"])
    add("spine (mid-hips -> mid-shoulders)",
        0.5 * (at["lShldr"] + at["rShldr"]) - 0.5 * (at["lThigh"] + at["rThigh"]),
        0.5 * (world[:, 11] + world[:, 12]) - 0.5 * (world[:, 23] + world[:, 24]), sol.valid)
    add("neck: FK neck->head vs mid-shoulders->mid-ears*", at["head"] - at["neck"],
        0.5 * (world[:, 7] + world[:, 8]) - 0.5 * (world[:, 11] + world[:, 12]),
        solved.get("neck", sol.valid))
    for s, hand in (("l", track.left_hand), ("r", track.right_hand)):
        h = np.zeros((len(hand), 21, 3))
        h[..., : min(3, hand.shape[-1])] = hand[..., :3]
        h = h @ mp2bvh
        names_h = hand_landmark_joints(s)
        has = np.isfinite(hand[:, 0, 0])
        add(f"{s}Hand wrist->middle MCP", at[names_h[9]] - at[names_h[0]], h[:, 9] - h[:, 0],
            has)
        phal = [(a, b) for a, b in ((1, 2), (2, 3), (3, 4), (5, 6), (6, 7), (7, 8), (9, 10),
                                    (10, 11), (11, 12), (13, 14), (14, 15), (15, 16), (17, 18),
                                    (18, 19), (19, 20))]
        pred = np.stack([at[names_h[b]] - at[names_h[a]] for a, b in phal], 1)
        obs = np.stack([h[:, b] - h[:, a] for a, b in phal], 1)
        m = has & sol.valid
        e = _angle(pred[m], obs[m]).ravel()
        out[f"{s} finger phalanges (15 bones)"] = (e, int(m.sum()))
        mc = np.stack([at[names_h[b]] - at[names_h[0]] for b in (5, 13, 17)], 1)
        mo = np.stack([h[:, b] - h[:, 0] for b in (5, 13, 17)], 1)
        out[f"{s} wrist->index/ring/pinky MCP"] = (_angle(mc[m], mo[m]).ravel(), int(m.sum()))
        # the hand as the pose model sees it: wrist -> index / pinky knuckle (19/20, 17/18)
        wr, ix, pk = (15, 19, 17) if s == "l" else (16, 20, 18)
        pose_dir = 0.5 * (world[:, ix] + world[:, pk]) - world[:, wr]
        add(f"{s}Hand vs pose wrist->knuckles", 0.5 * (at[names_h[5]] + at[names_h[17]])
            - at[names_h[0]], pose_dir, has)
    return out


def timing_table(tracks: dict[str, HolisticTrack], timing: dict[str, dict[str, float]]
                 ) -> None:
    from mocapnet_total.sources.holistic import HolisticResult

    print("\n4. Solver time per frame (ms; shared, loaded 2-core machine: noisy)")
    solver = BodySolver()
    for video, track in tracks.items():
        n = min(track.n_frames, 60)
        results = []
        for i in range(n):
            def part(a: np.ndarray, i: int = i) -> np.ndarray | None:
                return None if not np.isfinite(a[i]).all() else a[i]
            results.append(HolisticResult(part(track.face478), part(track.pose),
                                          part(track.pose_world), part(track.left_hand),
                                          part(track.right_hand)))
        start = time.perf_counter()
        for r in results:
            solver.solve_result(r, track.image_size)
        single = 1000.0 * (time.perf_counter() - start) / n
        print(f"{video:24s} whole video in one call {timing[video]['batch_ms']:7.3f}   "
              f"frame by frame {single:7.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path,
                    default=Path(tempfile.gettempdir()) / "mocapnet_total_holistic")
    ap.add_argument("--synthetic", type=int, default=500, help="random poses (0: skip)")
    args = ap.parse_args(argv)
    if args.synthetic:
        synthetic_table(args.synthetic)
    video_dir = SHARED / "real" / "video"
    if not video_dir.is_dir():
        print(f"\n{video_dir} not present: real-video tables skipped")
        return 0
    args.cache.mkdir(parents=True, exist_ok=True)
    tracks = {v: track_for(video_dir / v, args.cache, raw=False) for v in VIDEOS}
    wolf = "WolfgangLanger_Pexels.mp4"
    occlusion_table({"Holistic": track_for(video_dir / wolf, args.cache, raw=True),
                     "Holistic + Hands": tracks[wolf]})
    for v, t in tracks.items():
        vis = np.nanmedian(t.pose[:, :, 3], axis=0)
        shown = [k for k in range(33) if vis[k] >= 0.5]
        hands = int((np.isfinite(t.left_hand[:, 0, 0]) | np.isfinite(t.right_hand[:, 0, 0]))
                    .sum())
        print(f"\n{v}: {t.n_frames} frames {t.image_size[0]}x{t.image_size[1]}; pose landmarks "
              f"with median visibility >= 0.5: {shown}; frames with a hand: {hands}")
    timing = video_tables(tracks)
    timing_table(tracks, timing)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
