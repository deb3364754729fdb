"""Held-out R² of the shipped networks with the identity known: issue #15's goal.

The model cards' held-out R² (0.40–0.99 per channel) is measured on faces whose identity
(their proportions) is drawn at random, so one frame cannot tell a wide mouth from a
smile. This renders the same held-out draws (the cards' seed and sample count, the same
Sobol points for pose, expression, camera and noise) a second time with every identity
coefficient at 0: the mean face, which is exactly what the networks would read if the
person's identity were known and taken out perfectly. The learnt face of
``face/person.py`` removes the identity's 2D displacement under a nose-only pose, so it
can only approach this column, never pass it. Each cell is the R² at the cards' 1.5 % of
d_outer of 2D noise, and without noise in brackets.

Beside it, what a channel gives the landmarks to go by, on the rig's mean face seen from
the front at rest: how far the 70 points move in all (the norm of their 2D displacement)
over the channel's whole range, in % of d_outer, and the share of that motion no other
channel of the region can make (1: its own pattern; 0: a mix of the others'). Compare
the motion with the noise: 1.5 % of d_outer on each coordinate of each point.

Goal (issue #15): with the identity known, ≥ 0.95 for the jaw, the lids and the gaze, and
≥ 0.85 for every estimated channel.

    python benchmarks/r2_identity.py [--n 4096] [--precision fp32] [--models DIR]
        [--regions mouth]

Needs the ``train`` extra (torch) for the data pipeline the cards were scored with.
"""

from __future__ import annotations

import argparse

import numpy as np

from mocapnet_total.face.channels import BY_NAME
from mocapnet_total.face.ensemble import load_region
from mocapnet_total.face.rig import load_rig, pose_points
from mocapnet_total.face.sampling import SampleConfig
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.face.training import HELD_OUT_NOISE, make_data, r2_scores

STRICT = {"jaw_Xrotation", "orbicularis03.r_Xrotation", "orbicularis04.r_Xrotation",
          "eye.r_Xrotation", "eye.r_Yrotation"}
"""The jaw, the lids and the gaze: the channels whose goal is 0.95 (else 0.85)."""


def observability(channels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per channel: the 70 points' 2D motion over its range (% of d_outer, frontal, at
    rest, central differences) and the share of it outside the others' span."""
    rig = load_rig()
    names = [c.name for c in rig.channels]
    d_outer = float(np.linalg.norm(rig.points[36, :2] - rig.points[45, :2]))
    cols, spans = [], []
    for c in channels:
        k, spec = names.index(c), BY_NAME[c]
        half = max(abs(spec.lo), abs(spec.hi))
        up, down = np.zeros((1, len(names))), np.zeros((1, len(names)))
        up[0, k], down[0, k] = 0.25 * half, -0.25 * half
        per_degree = (pose_points(rig, up)[0] - pose_points(rig, down)[0])[:, :2] / (0.5 * half)
        cols.append(per_degree.ravel())
        spans.append(2.0 * half)
    jac = np.array(cols).T
    motion = np.linalg.norm(jac, axis=0) * np.array(spans) / d_outer * 100.0
    unique = np.empty(len(channels))
    for k in range(len(channels)):
        q, _ = np.linalg.qr(np.delete(jac, k, axis=1))
        res = jac[:, k] - q @ (q.T @ jac[:, k])
        unique[k] = np.linalg.norm(res) / np.linalg.norm(jac[:, k])
    return motion, unique


def scores(region: str, n: int | None, precision: str, models: str | None = None
           ) -> list[dict]:
    model = load_region(region, models, precision=precision)
    held = model.card["held_out"]
    task = TASKS[region]
    rows = {}
    for identity in (SampleConfig().identity_range, 0.0):
        for noise in (HELD_OUT_NOISE, 0.0):
            cfg = SampleConfig(noise=(noise, noise), identity_range=identity)
            x, y = make_data(task, n or held.get("requested", 16384), held["seed"], cfg,
                             variant=model.card["descriptor"]["variant"])
            rows[identity > 0, noise > 0] = r2_scores(model.predict(x), y)
    motion, unique = (np.full(len(task.channels), np.nan),) * 2 if region == "head" \
        else observability(task.channels)  # the head's channels turn the whole face
    return [{"channel": c, "today": rows[True, True][k], "today_clean": rows[True, False][k],
             "known": rows[False, True][k], "known_clean": rows[False, False][k],
             "goal": 0.95 if c in STRICT else 0.85, "motion": motion[k],
             "unique": unique[k]}
            for k, c in enumerate(task.channels)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=None,
                    help="held-out draws per region (default: the card's, 16384)")
    ap.add_argument("--precision", default="fp32", choices=["fp32", "int8"])
    ap.add_argument("--models", metavar="DIR",
                    help="networks from 'mocapnet-total train' (default: the shipped ones)")
    ap.add_argument("--regions", nargs="+", default=["reye", "mouth", "head"],
                    choices=["reye", "mouth", "head"])
    args = ap.parse_args()
    print(f"{args.precision} networks; R² at {HELD_OUT_NOISE:.1%} of d_outer of noise "
          "(noise-free in brackets)\n")
    print("| region | channel | today (identities drawn) | identity known (mean face) "
          "| goal | met with the identity known | points' motion over the range "
          "(% d_outer) | its own share |")
    print("|---|---|---|---|---|---|---:|---:|")
    for region in args.regions:
        for r in scores(region, args.n, args.precision, args.models):
            met = "yes" if r["known"] >= r["goal"] else "no"
            seen = ("–", "–") if region == "head" else (f"{r['motion']:.1f}",
                                                        f"{r['unique']:.2f}")
            print(f"| {region} | {r['channel']} | {r['today']:.3f} ({r['today_clean']:.3f}) "
                  f"| {r['known']:.3f} ({r['known_clean']:.3f}) | {r['goal']:.2f} | {met} "
                  f"| {seen[0]} | {seen[1]} |")


if __name__ == "__main__":
    main()
