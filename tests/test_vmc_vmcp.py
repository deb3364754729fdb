"""``--vmc`` received by an independent VMC implementation: vmcp (on its own OSC stack,
osc4py3), not python-osc, which the sender is built on. Every frame's shapes, bones,
root, state and time must parse as vmcp's events. Skips where vmcp is not installed
(the ``interop`` extra; CI installs it)."""

from __future__ import annotations

import gzip
import socket
import time
from pathlib import Path

import numpy as np
import pytest

vmcp_events = pytest.importorskip("vmcp.events")
pytest.importorskip("osc4py3")

from vmcp.facades import on_receive  # noqa: E402
from vmcp.osc import OSC  # noqa: E402
from vmcp.osc.backend.osc4py3 import as_comthreads as backend  # noqa: E402

from mocapnet_total.cli import main  # noqa: E402
from mocapnet_total.face.arkit import ARKIT_NAMES  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FRAMES = 20  # a burst well inside a UDP receive buffer


def _clip(path: Path) -> Path:
    """The first frames of a shipped real clip (single_face) as a landmark file."""
    sample = REPO / "samples" / "landmarks" / "single_face.jsonl.gz"
    lines = gzip.decompress(sample.read_bytes()).decode().splitlines()
    path.write_text("\n".join(lines[:FRAMES + 1]) + "\n")
    return path


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


pytestmark = pytest.mark.usefixtures("watchdog")  # a capture runs in-process


def test_vmcp_parses_every_frame_we_send_bundled_or_not(tmp_path: Path) -> None:
    """One OSC session for both runs: osc4py3's dispatcher is process-global."""
    events: list[object] = []
    port = _free_port()
    osc = OSC(backend)
    with osc.open():
        receiver = osc.create_receiver("127.0.0.1", port, "mocapnet-total-test").open()
        for kind in (vmcp_events.RootTransformEvent, vmcp_events.BoneTransformEvent,
                     vmcp_events.BlendShapeEvent, vmcp_events.BlendShapeApplyEvent,
                     vmcp_events.StateEvent, vmcp_events.RelativeTimeEvent):
            on_receive(receiver, kind, events.append)
        for unbundled in (False, True):
            events.clear()
            argv = ["capture", str(_clip(tmp_path / "clip.jsonl")), "--parts", "face",
                    "--vmc", f"127.0.0.1:{port}", "-q"]
            assert main(argv + (["--vmc-unbundled"] if unbundled else [])) == 0
            deadline = time.monotonic() + 15.0  # until every frame's every message is in
            while time.monotonic() < deadline and not _complete(events):
                osc.run()
                time.sleep(0.005)
            _check(events)


EXPECTED = {"RelativeTimeEvent": FRAMES, "BlendShapeApplyEvent": FRAMES, "StateEvent": FRAMES,
            "RootTransformEvent": FRAMES, "BlendShapeEvent": 52 * FRAMES,
            "BoneTransformEvent": 4 * FRAMES}
"""What a frame's messages make, times the frames (arrival order within a frame is the
sender's: a count must be waited for by kind, not by the first kind to be complete)."""


def _complete(events: list[object]) -> bool:
    return all(sum(type(e).__name__ == kind for e in events) >= n
               for kind, n in EXPECTED.items())


def _check(events: list[object]) -> None:
    def of(kind: type) -> list:
        return [e for e in events if isinstance(e, kind)]

    assert len(of(vmcp_events.RelativeTimeEvent)) == FRAMES
    assert len(of(vmcp_events.BlendShapeApplyEvent)) == FRAMES
    assert len(of(vmcp_events.StateEvent)) == FRAMES
    assert len(of(vmcp_events.RootTransformEvent)) == FRAMES
    shapes = of(vmcp_events.BlendShapeEvent)
    assert len(shapes) == 52 * FRAMES
    expected = {n[0].upper() + n[1:] for n in ARKIT_NAMES}  # VRM / Perfect Sync names
    assert {str(e.key) for e in shapes} == expected
    assert all(0.0 <= e.value <= 1.0 for e in shapes)
    bones = of(vmcp_events.BoneTransformEvent)
    assert len(bones) == 4 * FRAMES
    assert {e.joint.value for e in bones} == {"Neck", "Head", "LeftEye", "RightEye"}
    for e in bones:
        q = e.rotation
        assert np.linalg.norm([q.x, q.y, q.z, q.w]) == pytest.approx(1.0, abs=1e-5)
