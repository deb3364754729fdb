"""The batch driver: plan (skip what is done), run the rest on local worker processes or
on Ray, and record each outcome in the manifest as it comes.

Only the driver writes the manifest, so its records never interleave. Outputs are
whole or ``.partial`` (see :mod:`~mocapnet_total.batch.task`). A worker process that
dies (a native crash on some video) breaks the local pool: the inputs it held are
tried again in a fresh pool, and an input that was in flight in :data:`MAX_TRIES`
broken pools is recorded as failed.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import queue as queue_module
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mocapnet_total.batch.inputs import assign_names, expand, fingerprint
from mocapnet_total.batch.manifest import MANIFEST, ManifestWriter, Record, is_done, read_manifest
from mocapnet_total.batch.task import (
    KINDS,
    Task,
    TaskResult,
    init_worker,
    output_names,
    partial_path,
    report_to_queue,
)
from mocapnet_total.compositor import CaptureSettings
from mocapnet_total.errors import InputError, InputWarning
from mocapnet_total.progress import progress as progress_bar
from mocapnet_total.safe_write import EXISTS
from mocapnet_total.textio import count

__all__ = ["MAX_TRIES", "BatchReport", "Planned", "estimate_frames", "plan", "run_batch"]

MAX_TRIES = 2


@dataclass
class Planned:
    """What a batch will do: ``todo`` tasks, inputs ``skipped`` as done, and inputs
    ``refused`` up front (input path → one-line reason)."""

    todo: list[Task] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    refused: dict[str, str] = field(default_factory=dict)
    fingerprints: dict[str, dict[str, int]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)  # as the manifest records them


@dataclass
class BatchReport:
    done: list[TaskResult] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[TaskResult] = field(default_factory=list)
    seconds: float = 0.0
    manifest: Path | None = None

    @property
    def frames(self) -> int:
        return sum(r.frames for r in self.done)

    def line(self) -> str:
        rate = self.frames / self.seconds if self.seconds > 0 else 0.0
        return (f"{count(len(self.done), 'input')} captured ({count(self.frames, 'frame')}, "
                f"{rate:.1f} frames/s), {len(self.skipped)} skipped as done, "
                f"{len(self.failed)} failed, in {self.seconds:.1f} s")


def settings_record(settings: CaptureSettings, kinds: Sequence[str]) -> dict[str, Any]:
    """The settings as the manifest compares them: a change in any redoes the input, and
    so does a change of the networks (their cards carry their graphs' hashes)."""
    return {**settings.as_dict(), "outputs": list(kinds),
            "networks": networks_identity(settings.models)}


def networks_identity(models: str | None) -> str:
    """A short hash of the face networks' model cards in ``models`` (None: the shipped)."""
    from mocapnet_total.face.ensemble import model_dir
    from mocapnet_total.face.tasks import TASKS

    base = Path(models) if models is not None else model_dir()
    digest = hashlib.sha256()
    for name in sorted(TASKS):
        card = base / f"{name}.json"
        digest.update(card.read_bytes() if card.is_file() else b"missing")
    return digest.hexdigest()[:16]


def plan(inputs: Sequence[Path], out_dir: Path, settings: CaptureSettings,
         kinds: Sequence[str], force: bool = False, return_files: bool = False) -> Planned:
    """Which inputs to run, which are done already, and which cannot run (an output name
    taken by a file that this batch did not write, unless ``force``)."""
    unknown = set(kinds) - set(KINDS)
    if unknown:
        raise InputError(f"unknown output kind(s) {', '.join(sorted(unknown))}; kinds are "
                         f"{', '.join(KINDS)}")
    records = read_manifest(out_dir / MANIFEST)
    names = assign_names(inputs, {k: r.name for k, r in records.items() if r.name})
    wanted = settings_record(settings, kinds)
    planned = Planned(settings=wanted)
    for p in inputs:
        key = str(p)
        try:
            planned.fingerprints[key] = fp = fingerprint(p)
        except OSError as e:
            planned.refused[key] = f"{p}: {e.strerror or e}"
            continue
        if not force and is_done(records.get(key), fp, wanted, out_dir):
            planned.skipped.append(key)
            continue
        files = output_names(names[p], tuple(kinds))
        # this input's files by the name the manifest gave it (queued, failed or done)
        ours = (set(output_names(names[p], KINDS).values())
                if key in records and records[key].name == names[p] else set())
        clash = [n for n in files.values() if (out_dir / n).exists() and n not in ours]
        if clash and not force:
            planned.refused[key] = (f"{out_dir / clash[0]} {EXISTS.split(';')[0]} and the "
                                    "manifest does not list it as this input's; pass --force "
                                    "to overwrite it")
            continue
        planned.todo.append(Task(key, names[p], tuple(kinds), settings,
                                 None if return_files else str(out_dir)))
    return planned


def estimate_frames(path: str) -> int:
    """The frames an input holds, cheaply (0 when it cannot tell): the progress bar's total."""
    from mocapnet_total.sources.frames import IMAGE_SUFFIXES, kind_of
    from mocapnet_total.sources.jsonl import count_frame_lines

    try:
        kind = kind_of(path)
        p = Path(path)
        if kind == "video":
            import cv2

            from mocapnet_total.sources.mediapipe_quiet import native_stderr_off

            with native_stderr_off():  # FFmpeg's words on a damaged file: the task's to say
                cap = cv2.VideoCapture(path)
                n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
                cap.release()
            return max(n, 0)
        if kind == "images":
            return sum(1 for f in p.iterdir() if f.name.lower().endswith(IMAGE_SUFFIXES))
        if kind == "image" or p.name.lower().endswith(".pts"):
            return 1
        if p.is_dir():  # OpenPose: a JSON per frame
            return sum(1 for _ in p.glob("*.json"))
        if p.name.lower().endswith(".csv"):
            with open(p, "rb") as f:
                return max(sum(1 for _ in f) - 1, 0)
        return count_frame_lines(p)
    except Exception:  # only a progress estimate: the capture says what is wrong
        return 0


def run_batch(patterns: Sequence[str], out_dir: str | Path,
              settings: CaptureSettings | None = None,
              kinds: Sequence[str] = ("bvh", "csv", "jsonl"), workers: int | None = None,
              ray_address: str | None = None, return_files: bool = False,
              force: bool = False, progress: bool = True) -> BatchReport:
    """Capture every input ``patterns`` name into ``out_dir``, resumably (see the module
    docs). ``workers``: local processes (default: the cores); ``ray_address``: run on Ray
    instead ("auto" joins a running cluster or starts a local one). ``return_files``: the
    workers send the files back to this process, for clusters without a shared folder.
    """
    settings = settings or CaptureSettings()
    if "face" not in settings.parts:  # these hold the face channels
        kinds = [k for k in kinds if k not in ("csv", "jsonl", "arkit_csv")]
    if not kinds:
        raise InputError("no outputs asked for")
    inputs = expand(patterns)  # before making DIR: a pattern matching nothing leaves none
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    report = BatchReport(manifest=out / MANIFEST)
    with ManifestWriter(out / MANIFEST) as manifest:
        planned = plan(inputs, out, settings, kinds, force, return_files)
        wanted = planned.settings
        report.skipped = planned.skipped
        for key, why in planned.refused.items():
            result = TaskResult(key, "failed", error=why)
            report.failed.append(result)
            manifest.write(_record(result, "", planned.fingerprints.get(key, {}), wanted))
        if planned.todo and ray_address is not None:
            from mocapnet_total.batch.on_ray import connect

            connect(ray_address)  # before the bar: starting a local Ray takes seconds
        names = {t.input: t.name for t in planned.todo}
        manifest.write(*(Record(t.input, t.name, "queued", planned.fingerprints[t.input],
                                wanted) for t in planned.todo))
        estimates = {t.input: estimate_frames(t.input) for t in planned.todo}
        # the longest first, so that no worker is left with a long input at the end
        planned.todo.sort(key=lambda t: -estimates[t.input])
        with progress_bar(total=sum(estimates.values()) or None, unit="frame",
                          desc=_desc(0, len(planned.todo)),
                          disable=not progress or not planned.todo, smoothing=0.1) as bar:
            tally = _Tally(bar, estimates)

            def on_result(result: TaskResult) -> None:
                if result.files is not None:
                    _write_returned(out, names[result.input], result.files)
                    result.files = None
                (report.done if result.status == "done" else report.failed).append(result)
                manifest.write(_record(result, names[result.input],
                                       planned.fingerprints[result.input], wanted))
                for text in result.warnings:  # the driver's to show: one line each
                    warnings.warn(text, InputWarning, stacklevel=2)
                tally.ended(result)

            if planned.todo:
                if ray_address is not None:
                    from mocapnet_total.batch.on_ray import run_on_ray

                    run_on_ray(planned.todo, ray_address, on_result, tally.frames)
                else:
                    run_local(planned.todo, workers or _cores(), on_result, tally.frames)
    report.seconds = time.perf_counter() - start
    return report


class _Tally:
    """The progress bar over all inputs' frames: workers' counts as they come, each input
    settled from its result (counts sent after it are ignored; a retried input's
    first counts are taken back), the total corrected from estimate to actual."""

    def __init__(self, bar: Any, estimates: dict[str, int]) -> None:
        self.bar, self.estimates = bar, estimates
        self.shown: dict[str, int] = {}
        self.done: set[str] = set()

    def frames(self, key: str, n: int) -> None:
        if key in self.estimates and key not in self.done:  # not a late count or a stranger
            self.shown[key] = self.shown.get(key, 0) + n
            self.bar.update(n)

    def ended(self, result: TaskResult) -> None:
        self.done.add(result.input)
        self.bar.update(result.frames - self.shown.pop(result.input, 0))
        self.bar.set_description(_desc(len(self.done), len(self.estimates)))
        estimate = self.estimates[result.input]
        if result.frames != estimate and self.bar.total is not None:
            self.bar.total += result.frames - estimate
            self.bar.refresh()


def _cores() -> int:
    """The cores this process may use (a container's or a taskset's, where the OS says)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _desc(finished: int, total: int) -> str:
    return f"batch {finished}/{count(total, 'input')}"


def _record(result: TaskResult, name: str, fp: dict[str, int], settings: dict[str, Any]
            ) -> Record:
    return Record(result.input, name, "done" if result.status == "done" else "failed", fp,
                  settings, result.frames, round(result.seconds, 3), result.error,
                  dict(result.outputs), warnings=list(result.warnings))


def _write_returned(out: Path, name: str, files: dict[str, bytes]) -> None:
    """Files a worker sent back: each written as ``.partial`` and renamed when whole."""
    for file_name, data in files.items():
        partial = partial_path(out / file_name, name)
        partial.write_bytes(data)
        os.replace(partial, out / file_name)


def run_local(tasks: Sequence[Task], workers: int, on_result: Callable[[TaskResult], None],
              on_frames: Callable[[str, int], None]) -> None:
    """``tasks`` on ``workers`` local processes (spawned, one core each)."""
    ctx = multiprocessing.get_context("spawn")
    frames_queue = ctx.Queue()
    tries = {t.input: 0 for t in tasks}
    waiting = list(tasks)
    try:
        while waiting:
            pool = ProcessPoolExecutor(min(workers, len(waiting)), mp_context=ctx,
                                       initializer=init_worker,
                                       initargs=(frames_queue, os.getpid()))
            try:
                waiting = _run_pool(pool, waiting, 2 * workers, tries, frames_queue,
                                    on_result, on_frames)
            except BaseException:
                _kill(pool)  # an interrupt: what the workers were writing stays .partial
                raise
            finally:
                pool.shutdown(wait=True)
        for key, n in _drain(frames_queue):  # counts that came after their results
            on_frames(key, n)
    finally:
        frames_queue.close()
        frames_queue.join_thread()


def _run_pool(pool: ProcessPoolExecutor, tasks: list[Task], ahead: int,
              tries: dict[str, int], frames_queue: Any,
              on_result: Callable[[TaskResult], None], on_frames: Callable[[str, int], None]
              ) -> list[Task]:
    """Run ``tasks`` on ``pool``, ``ahead`` at a time (waiting on N futures costs O(N) a
    call, so not all at once). Returns the tasks to try again if the pool broke."""
    queued = list(reversed(tasks))
    running: dict[Future[TaskResult], Task] = {}
    again: list[Task] = []
    broken = False
    while running or (queued and not broken):
        while queued and not broken and len(running) < ahead:
            t = queued.pop()
            tries[t.input] += 1
            running[pool.submit(report_to_queue, t)] = t
        done, _ = wait(running, timeout=0.25, return_when=FIRST_COMPLETED)
        for key, n in _drain(frames_queue):
            on_frames(key, n)
        for fut in done:
            t = running.pop(fut)
            try:
                result = fut.result()
            except BrokenProcessPool:  # every future of this pool ends so from now on
                broken = True
                if tries[t.input] < MAX_TRIES:
                    again.append(t)
                    continue
                result = TaskResult(t.input, "failed", error="the worker process died "
                                    "while capturing it (a crash in native code)")
            on_result(result)
    return again + list(reversed(queued))


def _kill(pool: ProcessPoolExecutor) -> None:
    """End the pool's workers now rather than after their current input."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.kill()


def _drain(q: Any) -> Iterator[tuple[str, int]]:
    while True:
        try:
            yield q.get_nowait()
        except (queue_module.Empty, OSError, ValueError):
            return
