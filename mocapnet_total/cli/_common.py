"""Argument types and options that several commands share, and printing reports."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable
from pathlib import Path

Handler = Callable[[argparse.Namespace], int]

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3  # an unexpected exception: a bug, not the input
EXIT_INTERRUPTED = 130  # Ctrl-C, as a shell reports a process that SIGINT ended


def size(text: str) -> tuple[int, int]:
    """argparse type for ``WxH`` image sizes."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 1920x1080, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return w, h


def _whole_number(least: int, expected: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = least - 1
        if n < least:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return n
    return parse


positive_int = _whole_number(1, "a positive whole number")
"""argparse type for counts such as ``--every N``: a whole number ≥ 1."""
whole_number = _whole_number(0, "a whole number ≥ 0")
"""argparse type for counts where 0 means none, such as ``--refine N``."""


def non_negative(text: str) -> float:
    """argparse type for amounts such as ``--noise F``: a finite number ≥ 0."""
    try:
        x = float(text)
    except ValueError:
        x = -1.0
    if not 0.0 <= x < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number ≥ 0, got {text!r}")
    return x


def precision_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--precision", choices=["auto", "int8", "fp32"], default="auto",
                   help="the face networks' weights: 8-bit (int8; channels within ~0.1° of "
                        "float32) or the float32 originals; auto (default) takes int8 where "
                        "the CPU has int8 dot products (VNNI, AMX, Arm dotprod) and fp32 "
                        "elsewhere; 'mocapnet-total bench' times both")


def print_and_save(report: dict, table: str, args: argparse.Namespace) -> int:
    """Print a report's Markdown; write it and the JSON where --markdown / --json ask."""
    print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")
        print(f"wrote {args.markdown}")
    return EXIT_OK


def shared_data() -> Path | None:
    """The project's shared data folder, for commands whose defaults use it:
    ``$MOCAPNET_TOTAL_SHARED/data``, else ``../shared/data`` from the working directory or
    from the source tree; None when none exists. The library itself never looks."""
    here = Path(__file__).resolve().parents[2]
    bases = [os.environ.get("MOCAPNET_TOTAL_SHARED"), Path.cwd().parent / "shared",
             here.parent / "shared"]
    return next((Path(b) / "data" for b in bases if b and (Path(b) / "data").is_dir()), None)
