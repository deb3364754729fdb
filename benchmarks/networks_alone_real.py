"""The networks alone on the real faces, beside the default: median NME and the head
rotation against MediaPipe's Face Landmarker (mean angle after one offset, yaw slope).

``mocapnet-total evaluate real`` reports the default (the person's face learnt, the
expression fitted); this adds ``FaceCapture(person=False, expression_fit=False)``, the
figure docs/accuracy.md and the README give as "the networks alone". Run:
``OPENBLAS_NUM_THREADS=1 python benchmarks/networks_alone_real.py
../shared/data/real/stills/*.pts samples/landmarks/*.jsonl.gz``.
"""

from __future__ import annotations

import argparse

import numpy as np

from mocapnet_total.camera import default_camera
from mocapnet_total.evaluate.face_landmarker import load_face_landmarker
from mocapnet_total.evaluate.real import (
    CONFIDENCE_THRESHOLD,
    _run_capture,
    face_landmarker_folder,
    head_pose_agreement,
    load_real_set,
    sample_inputs,
)
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.face.fit import procrustes_nme
from mocapnet_total.face.reprojection import reproject
from mocapnet_total.face.rig import load_rig

SETTINGS = {"default": {}, "networks alone": {"person": False, "expression_fit": False}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", help="stills and landmark files (default: the "
                                             "shipped landmarks)")
    args = ap.parse_args()
    rig = load_rig()
    nme: dict[str, dict[str, list[float]]] = {s: {"stills": [], "videos": []} for s in SETTINGS}
    print("| video | setting | head vs Face Landmarker, mean (°) | yaw slope |\n|---|---|---|---|")
    for path in args.paths or sample_inputs():
        rs = load_real_set(path)
        if not len(rs.faces):
            continue
        camera = default_camera(rs.sequence.image_size)
        fl_path = face_landmarker_folder() / f"{rs.name}.npz"
        for setting, kw in SETTINGS.items():
            fc = FaceCapture(policy="neutral" if rs.still else "hold", **kw)
            batch = _run_capture(fc, rs, camera)
            px = reproject(batch, camera, rig)[rs.keep]
            nme[setting]["stills" if rs.still else "videos"] += [
                procrustes_nme(px[i], p, p[:, 2] >= CONFIDENCE_THRESHOLD)
                for i, p in enumerate(rs.faces)]
            if rs.still or not fl_path.is_file():
                continue
            rot = batch.head_rotation[rs.keep]
            agree = head_pose_agreement(rs, load_face_landmarker(fl_path), batch, rot, camera)
            slope = agree["capture"].get("yaw_slope")
            print(f"| {rs.name} | {setting} | {agree['capture']['mean_deg']:.1f} | "
                  f"{'–' if slope is None else f'{slope:.2f}'} |")
    print("\n| setting | median NME: all | videos | stills |\n|---|---|---|---|")
    for setting, groups in nme.items():
        every = groups["videos"] + groups["stills"]
        cells = [f"{np.median(v):.4f}" if v else "–"
                 for v in (every, groups["videos"], groups["stills"])]
        print(f"| {setting} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
