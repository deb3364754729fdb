"""``mocapnet-total evaluate``: accuracy reports (rig fit, synthetic faces, real faces)."""

from __future__ import annotations

import argparse

from mocapnet_total.cli._common import (
    Handler,
    non_negative,
    positive_int,
    precision_option,
    print_and_save,
    size,
    whole_number,
)
from mocapnet_total.errors import MocapnetError

HELP = "accuracy reports: rig fit, synthetic, real faces"


def add(p: argparse.ArgumentParser) -> Handler:
    p.add_argument("suite", choices=["rig", "synthetic", "real"],
                   help="rig: fit the face rig to real 2D faces (paper Table 2/3 protocol); "
                        "synthetic: head pose, gaze and channels on unseen synthetic faces "
                        "against cv2.solvePnP; real: end to end on real landmarks (default: "
                        "the shipped video landmarks), against a rigid mean face and "
                        "MediaPipe's Face Landmarker head pose")
    p.add_argument("inputs", nargs="*", metavar="FILE",
                   help=".pts stills (68/70 points; image beside them) or landmark files")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON")
    p.add_argument("--markdown", metavar="OUT", help="write the report's tables as Markdown")
    p.add_argument("--image-size", type=size, metavar="WxH",
                   help="image size where no image or header gives it")
    p.add_argument("--camera", metavar="fx,fy,cx,cy", help="intrinsics (default: f = larger "
                   "image side, centred)")
    p.add_argument("--n", type=positive_int, default=2000,
                   help="synthetic: held-out faces per noise level (default 2000)")
    p.add_argument("--noise", type=non_negative, nargs="+", metavar="F",
                   help="synthetic: noise levels as fractions of d_outer (default "
                        "0 0.01 0.015 0.02 0.04)")
    p.add_argument("--refine", type=whole_number, default=0, metavar="N",
                   help="synthetic, real: also evaluate FaceCapture(refine=N)")
    p.add_argument("--refine-for", choices=["pose", "armature"], default="pose",
                   help="with --refine: what the refinement fits (see capture --help)")
    precision_option(p)
    p.add_argument("--plots", metavar="DIR",
                   help="synthetic, real: write PNG plots into DIR (synthetic: error vs "
                        "yaw, error vs noise, cumulative head-pose/gaze error; real: "
                        "cumulative NME)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return run


def run(args: argparse.Namespace) -> int:
    from mocapnet_total.camera import parse_camera

    camera = parse_camera(args.camera) if args.camera else None
    if args.suite == "rig":
        from mocapnet_total.evaluate import rig_fit

        if not args.inputs:
            raise MocapnetError("evaluate rig needs FILE...: .pts stills or landmark files")
        report = rig_fit.evaluate_rig(rig_fit.expand_inputs(args.inputs), args.image_size,
                                      camera, progress=not args.quiet)
        table = rig_fit.markdown(report)
    elif args.suite == "synthetic":
        from mocapnet_total.evaluate import synthetic

        levels = synthetic.NOISE_LEVELS if not args.noise else tuple(args.noise)
        report = synthetic.evaluate_synthetic(args.n, refine=args.refine,
                                              refine_for=args.refine_for, noise_levels=levels,
                                              plots=args.plots, precision=args.precision)
        table = synthetic.markdown(report)
    else:
        from mocapnet_total.evaluate import real, rig_fit

        inputs = rig_fit.expand_inputs(args.inputs) if args.inputs else None
        report = real.evaluate_real(inputs, args.image_size, camera, refine=args.refine,
                                    refine_for=args.refine_for, precision=args.precision,
                                    plots=args.plots, progress=not args.quiet)
        table = real.markdown(report)
    return print_and_save(report, table, args)
