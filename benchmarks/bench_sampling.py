"""How fast the synthetic sample engine makes samples (issue: 2^20 for one region < 60 s).

    python benchmarks/bench_sampling.py [--log2n 20] [--region reye]

Prints samples per second and the projected time for the requested count. Run it on an
otherwise idle machine; the number goes into the README with this command.
"""

from __future__ import annotations

import argparse
import time

from mocapnet_total.face.sampling import generate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log2n", type=int, default=20)
    ap.add_argument("--region", default="reye", choices=["reye", "mouth", "head"])
    args = ap.parse_args()
    generate(1024, region=args.region, seed=0)  # warm caches (rig, bases)
    n = 2**args.log2n
    t = time.perf_counter()
    s = generate(n, region=args.region, seed=0)
    dt = time.perf_counter() - t
    print(f"{n} samples ({args.region}) in {dt:.1f} s: {n / dt:,.0f} samples/s, "
          f"{s.points.nbytes / 2**20:.0f} MiB of landmarks")


if __name__ == "__main__":
    main()
