"""``mocapnet-total capture``: any input (video, images, webcam, landmark files) to
BVH, CSV, JSONL, landmarks and a Rerun recording. ``demo`` runs the same on a sample."""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

from mocapnet_total.cli._common import (
    EXIT_OK,
    Handler,
    positive_int,
    precision_option,
    size,
    whole_number,
)
from mocapnet_total.errors import MocapnetError

if TYPE_CHECKING:
    from mocapnet_total.compositor import CaptureSettings, Summary
    from mocapnet_total.sinks import Outputs

HELP = "video, images, webcam or landmark files -> BVH (+ CSV, JSONL, .rrd)"


def add(p: argparse.ArgumentParser) -> Handler:
    p.add_argument("input", help="video, image, image folder (one frame an image, in the "
                                 "names' number order: f2 before f10), webcam index, or "
                                 "landmarks (.jsonl[.gz] from --landmarks, MocapNET .csv, "
                                 ".pts, an OpenPose JSON folder)")
    p.add_argument("--bvh", metavar="OUT", help="BVH on the MocapNET armature")
    p.add_argument("--csv", metavar="OUT", help="face channels per frame, CSV")
    p.add_argument("--jsonl", metavar="OUT", help="face channels, head pose, gaze, regions "
                                                  "(and from images each frame's file)")
    p.add_argument("--landmarks", metavar="OUT",
                   help="the landmarks (.jsonl[.gz]; with the body and hands where Holistic "
                        "ran), to capture again without the detector, to the same BVH")
    p.add_argument("--rrd", metavar="OUT", help="Rerun recording")
    p.add_argument("--arkit-csv", metavar="OUT",
                   help="ARKit's 52 blendshapes, head and eye angles per frame, in Live "
                        "Link Face's CSV layout (docs/avatars.md)")
    p.add_argument("--image-size", type=size, metavar="WxH",
                   help="image size for landmark files that do not carry one")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    capture_options(p)
    return run


def capture_options(p: argparse.ArgumentParser, viewer: bool = True) -> None:
    """The options ``capture``, ``demo`` and ``batch`` share: what runs, and (``viewer``)
    the live Rerun viewer."""
    p.add_argument("--armature", choices=["mocapnet", "person"], default="mocapnet",
                   help="the BVH's face bone offsets: MocapNET's (default), or the person's "
                        "face as learnt over the video (from a video or landmark "
                        "sequence; written when the capture ends)")
    p.add_argument("--parts", default="body,hands,face",
                   help="what the BVH carries: any of body,hands,face (default all)")
    p.add_argument("--camera", metavar="fx,fy,cx,cy",
                   help="intrinsics in pixels (default: f = larger image side, centred)")
    p.add_argument("--policy", choices=["auto", "hold", "neutral"], default="auto",
                   help="a face region that cannot run keeps its last value and the "
                        "person's face is learnt over the frames (hold), or each frame "
                        "stands alone, a region that cannot run going to 0 (neutral); "
                        "auto (default): neutral for images and .pts stills, hold for "
                        "videos, webcams and landmark sequences")
    p.add_argument("--eyes-together", action="store_true",
                   help="fill an occluded eye from the visible one")
    p.add_argument("--smooth", action="store_true", help="One Euro filter over time")
    p.add_argument("--raw-gaze", action="store_true",
                   help="the gaze channels as the networks give them: no One Euro filter "
                        "(on by default for video; a fixation's gaze is single-frame noise "
                        "around a still value)")
    p.add_argument("--refine", type=whole_number, default=0, metavar="N",
                   help="refine each frame by N rig least-squares evaluations from the "
                        "network's answer: much better head pose and jaw, at tens of times "
                        "the networks' cost (on stills 6 get what 30 do; on video 3 do, "
                        "since each frame starts from the face shape fitted so far; see "
                        "docs/accuracy.md)")
    p.add_argument("--refine-for", choices=["pose", "armature"], default="pose",
                   help="with --refine: 'pose' fits pose, expression and the person's face "
                        "shape (best head pose, gaze and expression values); 'armature' "
                        "then refits the expression on the armature's own face, pose and "
                        "gaze held, so the BVH reproduces the landmarks best on MocapNET's "
                        "armature")
    p.add_argument("--models", metavar="DIR",
                   help="face models from 'mocapnet-total train' (default: the shipped ones)")
    precision_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    if not viewer:
        return
    g = p.add_argument_group("Rerun viewer (the recording, live; with or without --rrd)")
    g.add_argument("--spawn", action="store_true",
                   help="start a Rerun viewer (or use the one on port 9876) and stream the "
                        "recording to it as frames come")
    g.add_argument("--connect", metavar="URL",
                   help="stream the recording to a running Rerun viewer at this gRPC URL, "
                        "e.g. rerun+http://127.0.0.1:9876/proxy (a port alone means "
                        "127.0.0.1)")
    g.add_argument("--rrd-image-every", type=positive_int, default=1, metavar="N",
                   help="log the input image every N-th frame only (default 1: all); "
                        "landmarks, skeleton and plots are logged every frame")
    v = p.add_argument_group("avatar apps (the VMC protocol, docs/avatars.md)")
    v.add_argument("--vmc", action="append", metavar="HOST:PORT",
                   help="stream each frame to a VMC receiver (VSeeFace, VMC4B, EVMC4U, ...; "
                        "the port defaults to 39539), at the source's pace (a file plays "
                        "in real time); give it again for more receivers")
    v.add_argument("--vmc-unbundled", action="store_true",
                   help="one UDP datagram per message instead of one OSC bundle a frame")


def vmc_targets(args: argparse.Namespace) -> tuple[str, ...]:
    """The ``--vmc`` receivers, each checked (a bad one is an error before any work)."""
    from mocapnet_total.vmc import parse_target

    targets = tuple(getattr(args, "vmc", None) or ())
    for t in targets:
        parse_target(t)
    return targets


def run(args: argparse.Namespace) -> int:
    from mocapnet_total.sinks import Outputs

    def path(v: str | None) -> Path | None:
        return Path(v) if v else None

    outputs = Outputs(bvh=path(args.bvh), csv=path(args.csv), jsonl=path(args.jsonl),
                      landmarks=path(args.landmarks), rrd=path(args.rrd),
                      arkit_csv=path(args.arkit_csv), vmc=vmc_targets(args),
                      vmc_bundled=not args.vmc_unbundled, force=args.force,
                      spawn=args.spawn, connect=args.connect)
    if not outputs.paths() and not outputs.recording and not outputs.vmc:
        raise MocapnetError("nothing to write: give at least one of --bvh, --csv, --jsonl, "
                            "--landmarks, --rrd, --arkit-csv, --vmc, --spawn, --connect")
    return capture_to(args.input, outputs, args)


def capture_to(source_path: str, outputs: Outputs, args: argparse.Namespace) -> int:
    """Capture ``source_path`` into ``outputs`` with the options in ``args``; prints the
    summary and the files written."""
    from mocapnet_total.sources.frames import kind_of
    from mocapnet_total.sources.mediapipe_quiet import native_stderr_off

    try:
        rgb = kind_of(source_path) != "landmarks"
    except MocapnetError:
        rgb = False  # open_source says what is wrong with it
    # MediaPipe's C++ log lines off the terminal (into the debug log; -v shows them live)
    with native_stderr_off() if rgb and not args.verbose else nullcontext():
        summary = _capture_source(source_path, outputs, args)
    print(f"mocapnet-total: {summary.line()}")
    for p in outputs.paths():
        print(f"  wrote {p}")
    return EXIT_OK


def _capture_source(source_path: str, outputs: Outputs, args: argparse.Namespace
                    ) -> Summary:
    from mocapnet_total.compositor import capture_file

    return capture_file(source_path, outputs, settings_from(args), progress=not args.quiet)


def settings_from(args: argparse.Namespace) -> CaptureSettings:
    """The capture options in ``args`` (``capture_options`` added them) as settings."""
    from mocapnet_total.camera import parse_camera
    from mocapnet_total.compositor import CaptureSettings, check_parts

    camera = parse_camera(args.camera) if args.camera else None
    return CaptureSettings(
        parts=check_parts(p.strip() for p in args.parts.split(",") if p.strip()),
        camera=None if camera is None else (camera.fx, camera.fy, camera.cx, camera.cy),
        armature=args.armature,
        policy=args.policy, eyes_together=args.eyes_together, smooth=args.smooth,
        raw_gaze=args.raw_gaze,
        refine=args.refine, refine_for=args.refine_for, models=args.models,
        precision=args.precision, image_size=getattr(args, "image_size", None),
        image_every=getattr(args, "rrd_image_every", 1))
