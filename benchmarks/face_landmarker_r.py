"""Each raw brow, lip, jaw, blink and smile channel against Face Landmarker's blendshape
on the same frames of the shipped clips: Pearson r, the networks alone → fitted.

This is the table in docs/accuracy.md ("The brow and mouth channels fitted to the
landmarks"). The channels are signed as the ARKit map uses them, and "networks" is
``FaceCapture(expression_fit=False)`` (the learnt face stays). The blendshapes come from
``samples/face_landmarker/<clip>.npz``. Run: ``python benchmarks/face_landmarker_r.py``.
"""

from __future__ import annotations

import numpy as np

from mocapnet_total.evaluate.real import face_landmarker_folder, load_real_set
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.shipped import samples_dir

CLIPS = ("WolfgangLanger_Pexels", "face_noface", "single_face")
ROWS = (  # Face Landmarker's shape, our channel, the sign the ARKit map reads it with
    ("browInnerUp", "oculi02.l_Xrotation", -1),
    ("browOuterUpLeft", "oculi02.l_Xrotation", -1),
    ("browOuterUpRight", "oculi02.r_Xrotation", -1),
    ("mouthUpperUpLeft", "oris05_Xrotation", -1),
    ("mouthUpperUpRight", "oris05_Xrotation", -1),
    ("mouthLowerDownLeft", "oris01_Xrotation", 1),
    ("mouthLowerDownRight", "oris01_Xrotation", 1),
    ("jawOpen", "jaw_Xrotation", 1),
    ("eyeBlinkLeft", "orbicularis03.l_Xrotation", 1),
    ("mouthSmileLeft", "levator03.l_Zrotation", 1),
)


def clip_r(clip: str) -> dict[str, tuple[float, float]]:
    """Per row: r of the networks' channel and of the fitted one."""
    rs = load_real_set(samples_dir() / "landmarks" / f"{clip}.jsonl.gz")
    seq = rs.sequence
    times = np.asarray(seq.frames, dtype=float) / seq.fps
    fl = np.load(face_landmarker_folder() / f"{clip}.npz")
    names = [str(x) for x in fl["blendshape_names"]]
    _, ours, theirs = np.intersect1d(rs.frames, fl["frames"], return_indices=True)
    out = {}
    runs = [FaceCapture(expression_fit=fit).process_batch(seq.face, seq.image_size,
                                                          timestamps=times)
            for fit in (False, True)]
    for shape, channel, sign in ROWS:
        theirs_v = fl["blendshapes"][theirs, names.index(shape)]
        r = [float(np.corrcoef(sign * b.values[rs.keep][ours][:, b.channel_names.index(
            channel)], theirs_v)[0, 1]) for b in runs]
        out[shape] = (r[0], r[1])
    return out


def main() -> None:
    results = {clip: clip_r(clip) for clip in CLIPS}

    def num(r: float) -> str:
        return f"{r:.2f}".replace("-", "−")

    print("| Face Landmarker shape, our channel | "
          + " | ".join(f"{c}: networks → fitted" for c in CLIPS) + " |")
    print("|---|" + "---|" * len(CLIPS))
    for shape, channel, sign in ROWS:
        cells = " | ".join(f"{num(results[c][shape][0])} → {num(results[c][shape][1])}"
                           for c in CLIPS)
        print(f"| {shape}, {'+' if sign > 0 else '−'}{channel.replace('rotation', '')} "
              f"| {cells} |")


if __name__ == "__main__":
    main()
