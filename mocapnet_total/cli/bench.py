"""``mocapnet-total bench``: speed and memory of every stage, with same-run ratios."""

from __future__ import annotations

import argparse

from mocapnet_total.cli._common import Handler, positive_int, print_and_save, shared_data

HELP = "speed and memory of every stage"


def add(p: argparse.ArgumentParser) -> Handler:
    p.add_argument("--frames", type=positive_int, default=5000, help="frames for throughput")
    p.add_argument("--calls", type=positive_int, default=500, help="calls for latency percentiles")
    p.add_argument("--video", metavar="FILE", help="video whose frames time the MediaPipe "
                   "detector (default ../shared/data/real/video/single_face.mp4; skipped "
                   "when absent or without mediapipe)")
    p.add_argument("--detector-frames", type=positive_int, default=30, metavar="N",
                   help="video frames the detector is timed on (default 30)")
    p.add_argument("--rerun-frames", type=positive_int, default=1000, metavar="N",
                   help="frames logged to a temporary .rrd (default 1000)")
    p.add_argument("--skip", nargs="+", choices=["detector", "rerun"], metavar="STAGE",
                   help="leave out optional stages: detector, rerun")
    p.add_argument("--json", metavar="OUT", help="write the numbers as JSON")
    p.add_argument("--markdown", metavar="OUT", help="write the tables as Markdown")
    return run


def run(args: argparse.Namespace) -> int:
    from mocapnet_total.evaluate import bench

    stages = [s for s in ("detector", "rerun") if s not in (args.skip or [])]
    video = args.video
    if video is None and (data := shared_data()) is not None:
        video = data / bench.DETECTOR_VIDEO
    report = bench.run(args.frames, args.calls, video=video,
                       detector_frames=args.detector_frames, rerun_frames=args.rerun_frames,
                       stages=stages)
    return print_and_save(report, bench.markdown(report), args)
