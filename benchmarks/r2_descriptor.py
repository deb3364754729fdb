"""Does the mouth's eNSRM carry the channels the shipped mouth network misses?

``benchmarks/r2_identity.py`` shows the smile (``levator03``), the cheeks (``levator06``)
and the mouth corners (``risorius03``) at R² 0.57–0.80 even with the identity known and
no noise. Here, on the same kind of faces (the mean face, no noise), three readers of
the same 24×24 descriptor are scored on one held-out set: the shipped network, a linear
map (ridge), and an encoder of the shipped architecture trained for a few minutes on
such faces alone (a fixed number of epochs, seeded). If the last reaches far higher,
the descriptor is not what loses them.

    python benchmarks/r2_descriptor.py [--samples 32768] [--epochs 100]

Needs the ``train`` extra (torch); one CPU thread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

from mocapnet_total.face.ensemble import load_region
from mocapnet_total.face.sampling import SampleConfig
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.face.training import Encoder, make_data, r2_scores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=32768)
    ap.add_argument("--epochs", type=int, default=100)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    task = TASKS["mouth"]
    clean = SampleConfig(noise=(0.0, 0.0), identity_range=0.0)
    x, y = make_data(task, args.samples, 101, clean)
    xv, yv = make_data(task, 8192, 202, clean)
    shipped = r2_scores(load_region("mouth", precision="fp32").predict(xv), yv)
    xa, xva = np.c_[x, np.ones(len(x))], np.c_[xv, np.ones(len(xv))]
    w = np.linalg.solve(xa.T @ xa + 1e-3 * np.eye(xa.shape[1]), xa.T @ y)
    ridge = r2_scores(xva @ w, yv)
    model = Encoder(task.n_inputs, len(task.channels), 256, 9, 0.0, 0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    xt, yt = torch.from_numpy(x), torch.from_numpy(task.normalise(y).astype(np.float32))
    start = time.perf_counter()
    for _ in range(args.epochs):
        model.train()
        order = torch.randperm(len(xt))
        for i in range(0, len(xt), 256):
            idx = order[i:i + 256]
            opt.zero_grad()
            nn.functional.mse_loss(model(xt[idx]), yt[idx]).backward()
            opt.step()
    model.eval()
    with torch.no_grad():
        fresh = r2_scores(task.denormalise(model(torch.from_numpy(xv)).numpy()), yv)
    print(f"{len(x)} training faces, {len(xv)} held out; the fresh encoder: {args.epochs} "
          f"epochs in {time.perf_counter() - start:.0f} s\n")
    print("| channel | shipped network | ridge | encoder trained on the mean face, no noise |")
    print("|---|---|---|---|")
    for c, a, b, d in zip(task.channels, shipped, ridge, fresh, strict=True):
        print(f"| {c} | {a:.3f} | {b:.3f} | {d:.3f} |")


if __name__ == "__main__":
    main()
