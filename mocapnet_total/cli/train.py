"""``mocapnet-total train``: train a face region's ensemble and export it to ONNX."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from mocapnet_total.cli._common import EXIT_OK, Handler, non_negative, positive_int, whole_number
from mocapnet_total.errors import MocapnetError

if TYPE_CHECKING:
    from mocapnet_total.face.tasks import TrainConfig

HELP = "train a face region ensemble from synthetic samples and export ONNX"


def add(p: argparse.ArgumentParser) -> Handler:
    from mocapnet_total.face.tasks import TrainConfig

    d = TrainConfig()
    p.add_argument("--region", choices=["reye", "mouth", "head", "all"], required=True)
    p.add_argument("--samples", type=positive_int, default=d.samples,
                   help=f"synthetic samples (default {d.samples}; the eye reads both eyes)")
    p.add_argument("--out", default="models", metavar="DIR",
                   help="where <region>.onnx and <region>.json go (default ./models)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--width", type=positive_int, default=d.width,
                   help=f"hidden layer width (default {d.width})")
    p.add_argument("--depth", type=positive_int, default=d.depth,
                   help=f"hidden dense layers, a skip every three (default {d.depth})")
    p.add_argument("--epochs", type=positive_int, default=d.epochs,
                   help=f"at most this many passes over the samples (default {d.epochs})")
    p.add_argument("--patience", type=whole_number, default=d.patience,
                   help=f"stop after this many epochs without a gain (default {d.patience})")
    p.add_argument("--min-gain", type=float, default=d.min_gain, metavar="F",
                   help="the share by which the held-out loss must fall to count as a gain "
                        f"(default {d.min_gain:g})")
    p.add_argument("--schedule", choices=["constant", "cosine"], default=d.lr_schedule,
                   help="learning rate: constant, or annealed to 0 over --epochs "
                        f"(default {d.lr_schedule})")
    p.add_argument("--identity-range", type=non_negative, default=d.identity_range, metavar="F",
                   help="training faces' identity coefficients uniform in ±F (default "
                        f"{d.identity_range:g}; 0: the mean face alone)")
    p.add_argument("--max-minutes", type=float, default=d.max_minutes,
                   help="stop a region's training after this long")
    p.add_argument("--threads", type=whole_number, default=0,
                   help="torch CPU threads (default all)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return run


def config_from(args: argparse.Namespace) -> TrainConfig:
    """The training recipe the options ask for (what the card's ``command`` repeats)."""
    from mocapnet_total.face.tasks import TrainConfig

    return TrainConfig(samples=args.samples, seed=args.seed, epochs=args.epochs,
                       max_minutes=args.max_minutes, width=args.width, depth=args.depth,
                       patience=args.patience, min_gain=args.min_gain,
                       lr_schedule=args.schedule, identity_range=args.identity_range)


def run(args: argparse.Namespace) -> int:
    config = config_from(args)  # a recipe that cannot train is refused first
    try:
        import torch
    except ImportError:
        raise MocapnetError("training needs the 'train' extra: pip install "
                            "'mocapnet-total[train]'") from None
    from mocapnet_total.face.training import train

    torch.set_num_threads(args.threads or os.cpu_count() or 1)
    out = Path(args.out)
    regions = ["reye", "mouth", "head"] if args.region == "all" else [args.region]
    for region in regions:
        card = train(region, config, out_dir=out, progress=not args.quiet).card
        width = max(len(c) for c in card["r2"])
        print(f"{region}: {card['samples']} training rows, {card['train_seconds']:.0f} s, "
              f"held-out R² (noise {card['held_out']['noise_fraction_of_d_outer']:.1%} "
              f"of d_outer, unseen identities):")
        for c, v in card["r2"].items():
            print(f"  {c:<{width}}  R² {v:6.3f}   MAE {card['mae_degrees'][c]:6.2f}°")
        print(f"wrote {out / (region + '.onnx')}, {out / (region + '.int8.onnx')} and "
              f"{out / (region + '.json')}")
    return EXIT_OK
