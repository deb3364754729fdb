"""MediaPipe's own output kept off the terminal: its C++ log and a protobuf warning.

MediaPipe's C++ side writes lines such as "INFO: Created TensorFlow Lite XNNPACK delegate
for CPU." and "W0000 … Feedback manager requires a model with a single signature
inference" straight to file descriptor 2, past Python, from its worker threads, whenever
one of its models starts: at start-up and again when a face or hand first appears in a
video. Beside the project's one-line errors and warnings they read like problems, and no
environment variable turns them off. :func:`native_stderr_off` (what ``capture`` wraps an
RGB capture in, unless ``-v``) points descriptor 2 into a temporary file for the whole
capture while Python's stderr keeps writing to the terminal; what MediaPipe said goes to
the debug log afterwards, and to stderr if the capture failed with an unexpected error,
so a real MediaPipe failure keeps its explanation. :func:`protobuf_warning_off` silences
the deprecation warning mediapipe 0.10.14 triggers on every frame.
"""

from __future__ import annotations

import io
import logging
import os
import sys
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from mocapnet_total.errors import MocapnetError

log = logging.getLogger(__name__)
STDERR_FD = 2  # what native code writes to, whatever sys.stderr has been replaced by


@contextmanager
def protobuf_warning_off() -> Iterator[None]:
    """mediapipe 0.10.14 calls a protobuf API that protobuf 4.25 marks deprecated."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype",
                                category=UserWarning)
        yield


@contextmanager
def native_stderr_off() -> Iterator[None]:
    """Descriptor 2 into a temporary file inside the block; Python's stderr (and the
    logging handlers writing to it) moved onto a copy of the old descriptor 2 meanwhile,
    where it wrote to descriptor 2 itself. One thread at a time: for a CLI run."""
    _flush(sys.stderr)
    try:
        terminal = os.dup(STDERR_FD)
    except OSError:  # no descriptor 2 at all: nothing to keep quiet
        yield
        return
    old = sys.stderr
    try:
        on_fd2 = old.fileno() == STDERR_FD
    except (AttributeError, OSError, ValueError):  # pytest's capture, a notebook's stream
        on_fd2 = False
    moved: io.TextIOWrapper | None = None
    handlers: list[logging.StreamHandler] = []
    if on_fd2:
        moved = io.TextIOWrapper(io.FileIO(os.dup(terminal), "w"), encoding=old.encoding,
                                 errors=old.errors, line_buffering=True, write_through=True)
        handlers = [h for h in _stream_handlers() if h.stream is old]
        for h in handlers:
            h.setStream(moved)
        sys.stderr = moved
    capture = tempfile.TemporaryFile()
    os.dup2(capture.fileno(), STDERR_FD)
    failed = False
    try:
        yield
    except (MocapnetError, KeyboardInterrupt):
        raise  # the project's own errors say what went wrong; MediaPipe's log is noise
    except BaseException:
        failed = True
        raise
    finally:
        _flush(sys.stderr)
        os.dup2(terminal, STDERR_FD)
        os.close(terminal)
        if moved is not None:
            sys.stderr = old
            for h in handlers:
                h.setStream(old)
            moved.close()
        capture.seek(0)
        text = capture.read().decode("utf-8", "replace").strip()
        capture.close()
        if text:
            log.debug("MediaPipe's native log:\n%s", text)
            if failed:
                old.write(text + "\n")
                _flush(old)


def _stream_handlers() -> list[logging.StreamHandler]:
    loggers = [logging.getLogger(), *(v for v in logging.Logger.manager.loggerDict.values()
                                      if isinstance(v, logging.Logger))]
    return [h for lg in loggers for h in lg.handlers if isinstance(h, logging.StreamHandler)]


def _flush(stream: object) -> None:
    try:
        stream.flush()  # type: ignore[attr-defined]
    except (AttributeError, OSError, ValueError):
        pass
