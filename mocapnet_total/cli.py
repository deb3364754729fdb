"""The ``mocapnet-total`` command line.

``main(argv) -> int`` is what tests call; ``run()`` is the console script. Errors the
project raises on purpose become one line on stderr and a non-zero exit here, and only
here.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from mocapnet_total import __version__
from mocapnet_total.errors import MocapnetError, NotBuiltError

log = logging.getLogger("mocapnet_total")

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_NOT_BUILT = 3

Handler = Callable[[argparse.Namespace], int]

# Subcommands the project will have; each is registered by a function below. Those that
# are not built yet say so and exit with EXIT_NOT_BUILT.
PLANNED = {
    "demo": "run the embedded sample and write BVH, CSV, JSONL and a Rerun recording",
    "capture": "video, images, webcam or landmark files -> BVH (+ CSV, JSONL, .rrd)",
    "merge": "replace the neck-up channels of a MocapNET body BVH with face output",
    "train": "train a face region ensemble from synthetic samples and export ONNX",
    "evaluate": "accuracy reports: rig fit, synthetic, real faces",
    "bench": "speed and memory of every stage",
    "view": "open a .rrd recording, or turn any BVH into one",
}


def _not_built(name: str) -> Handler:
    def handler(args: argparse.Namespace) -> int:
        raise NotBuiltError(f"'{name}' is not built yet in mocapnet-total {__version__}")

    return handler


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 1920x1080, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return w, h


def _evaluate(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from mocapnet_total.camera import parse_camera

    camera = parse_camera(args.camera) if args.camera else None
    if args.suite == "rig":
        from mocapnet_total.evaluate import rig_fit

        if not args.inputs:
            raise MocapnetError("evaluate rig needs FILE...: .pts stills or landmark files")
        report = rig_fit.evaluate_rig(rig_fit.expand_inputs(args.inputs), args.image_size,
                                      camera, progress=not args.quiet)
        table = rig_fit.markdown(report)
    else:
        raise NotBuiltError(f"'evaluate {args.suite}' is not built yet in mocapnet-total "
                            f"{__version__}")
    print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")
        print(f"wrote {args.markdown}")
    return EXIT_OK


def _add_evaluate(p: argparse.ArgumentParser) -> Handler:
    p.add_argument("suite", choices=["rig", "synthetic", "real"],
                   help="rig: fit the face rig to real 2D faces (paper Table 2/3 protocol)")
    p.add_argument("inputs", nargs="*", metavar="FILE",
                   help=".pts stills (68/70 points; image beside them) or landmark files")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON")
    p.add_argument("--markdown", metavar="OUT", help="write the table as Markdown")
    p.add_argument("--image-size", type=_size, metavar="WxH",
                   help="image size where no image or header gives it")
    p.add_argument("--camera", metavar="fx,fy,cx,cy", help="intrinsics (default: f = larger "
                   "image side, centred)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return _evaluate


BUILT: dict[str, Callable[[argparse.ArgumentParser], Handler]] = {
    "evaluate": _add_evaluate,
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mocapnet-total",
        description="Total capture for MocapNET: body, hands and face into one BVH.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in PLANNED.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name in BUILT:
            p.set_defaults(handler=BUILT[name](p))
        else:
            p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
            p.set_defaults(handler=_not_built(name))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        format="mocapnet-total: %(levelname)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.handler(args)
    except NotBuiltError as e:
        print(f"mocapnet-total: {e}", file=sys.stderr)
        return EXIT_NOT_BUILT
    except MocapnetError as e:
        print(f"mocapnet-total: error: {e}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("mocapnet-total: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    sys.exit(main())
