"""One input of a batch, as a worker runs it: capture to ``<name>.partial.<ext>`` files
(the format still goes by the suffix), then rename each to its final name. A killed
worker leaves ``.partial`` files (the in-progress ones, marked as such); the next run
writes them afresh.

:func:`run_task` never raises for a bad input: the error comes back as one line in the
result, so the batch goes on. It keeps one FaceCapture per settings in the worker
process (reset per input: the result never depends on what the worker did before).
:func:`init_worker` makes a local worker process use one core and die with the batch.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mocapnet_total.compositor import CaptureSettings, capture_file
from mocapnet_total.errors import InputWarning, MocapnetError
from mocapnet_total.face.capture import FaceCapture
from mocapnet_total.sinks import Outputs
from mocapnet_total.textio import one_line

__all__ = ["KINDS", "PARTIAL", "SUFFIXES", "Task", "TaskResult", "Throttled", "init_worker",
           "output_names", "partial_path", "report_to_queue", "run_task"]

SUFFIXES = {"bvh": ".bvh", "csv": ".csv", "jsonl": ".jsonl",
            "landmarks": ".landmarks.jsonl.gz", "rrd": ".rrd", "arkit_csv": ".arkit.csv"}
"""Output kind (a field of :class:`~mocapnet_total.sinks.Outputs`) → file suffix."""
KINDS = tuple(SUFFIXES)
PARTIAL = ".partial"


@dataclass(frozen=True)
class Task:
    """One input to capture: ``out_dir`` None returns the files' bytes instead (a
    cluster whose workers cannot write the batch's folder)."""

    input: str
    name: str
    kinds: tuple[str, ...]
    settings: CaptureSettings
    out_dir: str | None


@dataclass
class TaskResult:
    input: str
    status: str  # "done" or "failed"
    frames: int = 0
    seconds: float = 0.0
    error: str | None = None
    outputs: dict[str, int] = field(default_factory=dict)  # file name -> size
    files: dict[str, bytes] | None = None  # with out_dir None: file name -> bytes
    warnings: list[str] = field(default_factory=list)  # what the input's capture warned


def output_names(name: str, kinds: tuple[str, ...]) -> dict[str, str]:
    """Output kind → file name, e.g. ``{"bvh": "clip.bvh"}``."""
    return {k: name + SUFFIXES[k] for k in kinds}


def partial_path(final: Path, name: str) -> Path:
    """``clip.partial.bvh`` for ``clip.bvh``: where an output grows until it is whole."""
    return final.with_name(name + PARTIAL + final.name[len(name):])


_face_captures: dict[tuple[Any, ...], FaceCapture] = {}


def _face_capture(settings: CaptureSettings) -> FaceCapture:
    key = (settings.models, settings.policy, settings.eyes_together, settings.smooth,
           settings.refine, settings.refine_for, settings.precision)
    if key not in _face_captures:
        if len(_face_captures) >= 4:
            _face_captures.clear()
        _face_captures[key] = settings.face_capture()
    return _face_captures[key]


def run_task(task: Task, on_frames: Callable[[int], None] | None = None) -> TaskResult:
    """Capture ``task.input``; outputs appear under their final names only when whole."""
    from mocapnet_total.sources.frames import kind_of
    from mocapnet_total.sources.mediapipe_quiet import native_stderr_off

    start = time.perf_counter()
    with (tempfile.TemporaryDirectory(prefix="mocapnet-batch-") if task.out_dir is None
          else nullcontext(task.out_dir)) as out_dir:
        names = output_names(task.name, task.kinds)
        final = {k: Path(out_dir) / n for k, n in names.items()}
        partial = {k: partial_path(p, task.name) for k, p in final.items()}
        for p in partial.values():
            p.unlink(missing_ok=True)
        outputs = Outputs(**partial, force=True)
        said: list[str] = []
        try:
            try:
                rgb = kind_of(task.input) != "landmarks"
            except MocapnetError:
                rgb = False
            settings = task.settings.for_input(task.input)
            with native_stderr_off() if rgb else nullcontext(), _warnings_kept(said):
                summary = capture_file(task.input, outputs, settings,
                                       face_capture=_face_capture(settings),
                                       on_frames=on_frames)
        except Exception as e:  # one input's failure, whatever it is, is its own
            for p in partial.values():
                p.unlink(missing_ok=True)
            return TaskResult(task.input, "failed", seconds=time.perf_counter() - start,
                              error=_one_line(e), warnings=said)
        for k in final:
            os.replace(partial[k], final[k])
        sizes = {names[k]: final[k].stat().st_size for k in final}
        files = ({names[k]: final[k].read_bytes() for k in final}
                 if task.out_dir is None else None)
    return TaskResult(task.input, "done", summary.frames, time.perf_counter() - start,
                      outputs=sizes, files=files, warnings=said)


@contextmanager
def _warnings_kept(said: list[str]) -> Iterator[None]:
    """Puts the input warnings raised inside (a video cut short, files in a folder that
    are not images, several faces) into ``said``, one line each, for the result and the
    manifest: a worker's own warnings went to its stderr in Python's two-line form, and
    nowhere else. Other warnings are shown as they would have been."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, InputWarning):
                    text = one_line(str(w.message))
                    if text not in said:
                        said.append(text)
                else:
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def _one_line(e: BaseException) -> str:
    text = one_line(str(e))
    if isinstance(e, OSError) and e.filename is not None and e.strerror:
        text = f"{e.filename}: {e.strerror}"
    if not isinstance(e, (MocapnetError, OSError)):  # a bug, not the input
        text = f"internal error: {type(e).__name__}: {text}"
    return text or type(e).__name__


# ------------------------------------------------------------------------------------
# Local worker processes
# ------------------------------------------------------------------------------------

_queue: Any = None


def init_worker(queue: Any, driver_pid: int) -> None:
    """In each local worker process: one BLAS thread (onnxruntime has one per network
    already), Ctrl-C left to the driver, and death with the driver: Linux's parent-death
    signal, else a watchdog on the parent's pid. ``queue`` carries frame counts back."""
    global _queue
    _queue = queue
    from threadpoolctl import threadpool_limits

    _limits.append(threadpool_limits(limits=1))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from tqdm import tqdm

    # tqdm's default lock is a multiprocessing one, named in the resource tracker; a
    # worker the driver kills on Ctrl-C would leave it behind with a warning
    tqdm.set_lock(threading.RLock())
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    else:
        threading.Thread(target=_watch_parent, args=(driver_pid,), daemon=True).start()
    if os.getppid() != driver_pid:  # the driver died before we were ready
        os._exit(1)


_limits: list[Any] = []  # keeps the BLAS limit alive for the worker's life


def _watch_parent(driver_pid: int) -> None:
    while os.getppid() == driver_pid:
        time.sleep(0.5)
    os._exit(1)


class Throttled:
    """Frame counts for ``send(key, n)`` at most every ``every`` seconds: a message per
    32-frame batch costs a Ray actor call each. What is left unsent at the end the driver
    takes from the result."""

    def __init__(self, send: Callable[[str, int], None], key: str, every: float = 0.5
                 ) -> None:
        self.send, self.key, self.every = send, key, every
        self.pending, self.last = 0, time.monotonic()

    def __call__(self, n: int) -> None:
        self.pending += n
        now = time.monotonic()
        if now - self.last >= self.every:
            self.send(self.key, self.pending)
            self.pending, self.last = 0, now


def report_to_queue(task: Task) -> TaskResult:
    """:func:`run_task` in a local worker, reporting frames through the worker's queue."""
    queue = _queue
    if queue is None:
        return run_task(task)
    return run_task(task, Throttled(lambda key, n: queue.put((key, n)), task.input))
