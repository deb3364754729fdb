"""Descriptor throughput: eNSRM of 100k faces per region (paper and dual variants).

    python benchmarks/bench_descriptor.py
"""

from __future__ import annotations

import time

from mocapnet_total.face.descriptor import ensrm, ensrm_left_eye
from mocapnet_total.face.regions import REGIONS
from mocapnet_total.face.sampling import generate


def main() -> None:
    faces = generate(100_000, seed=0).points
    for variant in ("paper", "dual"):
        for name, region in REGIONS.items():
            t = time.perf_counter()
            ensrm(faces, region, variant=variant)
            print(f"{variant:5s} {name:6s} 100k faces: {time.perf_counter() - t:.2f} s")
        t = time.perf_counter()
        ensrm_left_eye(faces, variant=variant)
        print(f"{variant:5s} leye   100k faces: {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    main()
