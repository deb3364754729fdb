"""Grouped encoder (one network, all of a region's channels) vs one encoder per channel.

The paper trains one encoder per output DoF; the project ships one grouped encoder per
region. This trains both on the same data with the same budget per network and prints
held-out R² per channel, so the choice rests on a measurement (README, model cards).

    python benchmarks/compare_grouped.py [--region head] [--samples 32768] [--epochs 6]
        [--equal-time]   # the grouped network trains as long as all per-channel ones
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mocapnet_total.face.sampling import SampleConfig
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.face.training import HELD_OUT_NOISE, Encoder, make_data, r2_scores


def fit(x: np.ndarray, y: np.ndarray, n_out: int, epochs: int, seed: int,
        seconds: float = float("inf")) -> tuple[Encoder, int]:
    """Train for ``epochs`` or until ``seconds`` of CPU time have passed (whole epochs);
    return the model and the epochs it ran. CPU time, not wall time, so that other work
    on the machine does not tilt the comparison."""
    torch.manual_seed(seed)
    model = Encoder(x.shape[1], n_out)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    start = time.process_time()
    done = 0
    while done < epochs and time.process_time() - start < seconds:
        done += 1
        model.train()
        order = torch.randperm(len(xt))
        for i in range(0, len(xt), 256):
            idx = order[i:i + 256]
            opt.zero_grad()
            loss = ((model(xt[idx]) - yt[idx]) ** 2).mean()
            loss.backward()
            opt.step()
    return model.eval(), done


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", default="head", choices=sorted(TASKS))
    ap.add_argument("--samples", type=int, default=2**15)
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--equal-time", action="store_true",
                    help="give the grouped network the per-channel networks' total training "
                         "time (whole epochs) instead of the same epochs")
    args = ap.parse_args()
    torch.set_num_threads(2)
    task = TASKS[args.region]
    x, y = make_data(task, args.samples, seed=0)
    xv, yv = make_data(task, 4096, seed=99, config=SampleConfig(
        noise=(HELD_OUT_NOISE, HELD_OUT_NOISE)))
    yn = task.normalise(y).astype(np.float32)
    t = time.process_time()
    r2_s = []
    for c in range(len(task.channels)):
        single, _ = fit(x, yn[:, c:c + 1], 1, args.epochs, 0)
        with torch.no_grad():
            p = single(torch.from_numpy(xv)).numpy()[:, 0]
        lo, hi = task.lo[c], task.hi[c]
        r2_s.append(r2_scores((lo + (p + 2) * (hi - lo) / 4)[:, None], yv[:, c:c + 1])[0])
    t_s = time.process_time() - t
    t = time.process_time()
    grouped, g_epochs = fit(x, yn, len(task.channels), 10**6 if args.equal_time else args.epochs,
                            0, t_s if args.equal_time else float("inf"))
    with torch.no_grad():
        r2_g = r2_scores(task.denormalise(grouped(torch.from_numpy(xv)).numpy()), yv)
    t_g = time.process_time() - t
    print(f"{args.region}: {len(x)} rows, {args.epochs} epochs per per-channel network, "
          f"{g_epochs} for the grouped one")
    print("| channel | grouped R² | per-channel R² |\n|---|---|---|")
    for c, a, b in zip(task.channels, r2_g, r2_s, strict=True):
        print(f"| {c} | {a:.3f} | {b:.3f} |")
    print(f"| mean | {np.mean(r2_g):.3f} | {np.mean(r2_s):.3f} |")
    print(f"training CPU time: grouped {t_g:.0f} s, per-channel {t_s:.0f} s (all networks)")


if __name__ == "__main__":
    main()
