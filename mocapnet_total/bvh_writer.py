"""Writing BVH text: the header, the MOTION rows and the streaming writer.

Numbers are written with Python's shortest round-trip representation, so load → save →
load is exact (:mod:`mocapnet_total.bvh` reads). :class:`BvhWriter` writes the header
with a fixed-width ``Frames:`` field, appends and flushes each batch of frames as it is
produced and patches the count in place on close: a capture killed midway leaves a file
whose written frames all load (with a ``BvhFrameCountWarning``). Joints it opens as
``patchable`` get fixed-width OFFSET fields, filled in at close the same way.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapnet_total.armature import Armature, Joint
from mocapnet_total.closing import Closing
from mocapnet_total.textio import StrPath, cut_zeros, format_number

__all__ = ["OFFSET_WIDTH", "BvhWriter", "check_frame_time", "check_frames", "format_header",
           "format_rows"]

# Width of the Frames: field the streaming writer reserves (patched in place on close).
_COUNT_WIDTH = 12


def format_rows(frames: NDArray[np.float64],
                texts: Mapping[int, Sequence[str]] | None = None) -> str:
    """MOTION lines for ``frames``: each value as :func:`format_number` writes it, but a
    whole block at once, every float formatted by ``repr`` in C, then ".0" cut before
    each separator (shortest-repr text never ends in 0 after the point otherwise).
    Byte-identical to the value-by-value form (tested).

    Where many columns are +0 on every row of the block (the body at rest under a face,
    92 % of the 498 columns on face rows), one ``%`` of a row template with those as a
    literal "0" formats only the others: 3.3× the speed of the list's ``repr`` there;
    ``texts`` gives some columns' ``repr`` per row, already made (a capture formats its
    face values once for every writer: :func:`~mocapnet_total.textio.float_texts`).
    Otherwise ``repr`` of the block's list, which is 15 % faster than the template on
    dense rows; where most values are exactly 0 those are made ints first, so they skip
    float formatting."""
    if not frames.size:
        return "\n" * len(frames)
    _check_texts(frames, texts or {})
    zero = (frames == 0) & ~np.signbit(frames)  # -0.0 stays a float: it prints "-0"
    still = zero.all(axis=0)
    if still.mean() > _MOSTLY_ZERO:
        texts = {c: t for c, t in (texts or {}).items() if not still[c]}
        row = " ".join(["0" if s else "%s" if c in texts else "%r"
                        for c, s in enumerate(still.tolist())]) + "\n"
        moving = np.flatnonzero(~still)
        table = np.empty((len(frames), len(moving)), dtype=object)
        table[:] = frames[:, moving]
        for k, c in enumerate(moving.tolist()):
            if c in texts:
                table[:, k] = texts[c]
        return cut_zeros((row * len(frames)) % tuple(table.ravel().tolist()), " ")
    if zero.mean() > _MOSTLY_ZERO:
        values = frames.astype(object)
        values[zero] = 0
        rows = values.tolist()
    else:
        rows = frames.tolist()
    text = repr(rows).replace(".0,", ",").replace(".0]", "]")
    return text[2:-2].replace("], [", "\n").replace(", ", " ") + "\n"


def _check_texts(frames: NDArray[np.float64], texts: Mapping[int, Sequence[str]]) -> None:
    """Texts made elsewhere must be a column's: one a row, the first and the last
    reading back as its values (a cheap check that catches another column's)."""
    for c, t in texts.items():
        if len(t) != len(frames) or float(t[0]) != frames[0, c] or \
                float(t[-1]) != frames[-1, c]:
            raise ValueError(f"the texts given for column {c} are not its values")


_MOSTLY_ZERO = 0.25  # above this share of exact zeros (or still columns) a detour pays


OFFSET_WIDTH = 14
"""Characters of each OFFSET number of a joint whose offset a writer patches at close
(:class:`BvhWriter`'s ``patchable``): 6 decimals of a cm, right-aligned."""


def _fixed(v: float) -> str:
    text = f"{v:{OFFSET_WIDTH}.6f}"
    if len(text) != OFFSET_WIDTH:
        raise ValueError(f"an offset of {v} cm does not fit {OFFSET_WIDTH} characters")
    return text


def format_header(armature: Armature, fixed: Collection[str] = ()) -> str:
    """The HIERARCHY section (up to but not including MOTION), each joint as listed;
    the joints in ``fixed`` write their OFFSET in fixed-width fields (:data:`OFFSET_WIDTH`)
    that can be overwritten in place."""
    fixed = set(fixed)
    out: list[str] = ["HIERARCHY\n"]
    open_joints: list[Joint] = []  # the chain of blocks still open, root first

    def close_block() -> None:
        joint = open_joints.pop()
        pad = "  " * len(open_joints)
        if joint.end_site is not None:
            end = " ".join(map(format_number, joint.end_site))
            out.append(f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {end}\n{pad}  }}\n")
        out.append(f"{pad}}}\n")

    # Joints are in depth-first order (Armature checks it), so a stack nests them.
    for joint in armature.joints:
        while open_joints and open_joints[-1].name != joint.parent:
            close_block()
        pad = "  " * len(open_joints)
        number = _fixed if joint.name in fixed else format_number
        out.append(f"{pad}{'ROOT' if joint.parent is None else 'JOINT'} {joint.name}\n"
                   f"{pad}{{\n"
                   f"{pad}  OFFSET {' '.join(map(number, joint.offset))}\n"
                   f"{pad}  CHANNELS {len(joint.channels)}"
                   f"{''.join(' ' + c for c in joint.channels)}\n")
        open_joints.append(joint)
    while open_joints:
        close_block()
    return "".join(out)


def check_frames(frames: ArrayLike, armature: Armature) -> NDArray[np.float64]:
    values = np.asarray(frames, dtype=np.float64)
    if values.ndim == 1:
        values = values[None]
    if values.ndim != 2 or values.shape[1] != armature.n_channels:
        raise ValueError(f"frames of shape {np.shape(frames)} do not fit an armature with "
                         f"{armature.n_channels} channels")
    if not np.isfinite(values).all():
        raise ValueError("frames hold NaN or infinite values, which BVH cannot carry")
    return values


def check_frame_time(frame_time: float) -> float:
    t = float(frame_time)
    if not np.isfinite(t) or t < 0:
        raise ValueError(f"frame time must be a non-negative number, got {frame_time}")
    return t


class BvhWriter(Closing):
    """Write a BVH file frame by frame, flushing each so a killed capture stays loadable.

    Use as a context manager::

        with BvhWriter("out.bvh", default_armature(), 0.04) as w:
            for frame in frames:
                w.write(frame)

    ``fsync=True`` also forces each write to disk (survives power loss, costs speed).
    ``patchable`` joints get fixed-width OFFSET fields, which :meth:`set_offsets` fills
    in at close (until then, and in a killed capture's file, they hold the armature's).
    """

    def __init__(self, path: StrPath, armature: Armature, frame_time: float, *,
                 fsync: bool = False, patchable: Collection[str] = ()) -> None:
        self.path = Path(path)
        self.armature = armature
        self.frame_time = check_frame_time(frame_time)
        self.frames_written = 0
        self._fsync = fsync
        self._file: BinaryIO | None = None
        self._offsets: dict[str, tuple[float, float, float]] = {}
        text = format_header(armature, patchable)
        self._offset_at = {}  # joint -> byte position of its OFFSET numbers
        for name in patchable:
            kind = "ROOT" if armature.parent_of(name) is None else "JOINT"
            at = text.index("OFFSET ", text.index(f"{kind} {name}\n")) + len("OFFSET ")
            self._offset_at[name] = len(text[:at].encode("utf-8"))
        head = (text + "MOTION\nFrames: ").encode("utf-8")
        self._count_at = len(head)
        tail = f"\nFrame Time: {format_number(self.frame_time)}\n".encode()
        self._file = open(self.path, "wb")  # closed in close()
        try:
            self._file.write(head + self._count_field(0) + tail)
            self._flush()
        except BaseException:
            self._file.close()
            self._file = None
            raise

    @staticmethod
    def _count_field(count: int) -> bytes:
        return f"{count:<{_COUNT_WIDTH}d}".encode()

    def set_offsets(self, offsets: Mapping[str, ArrayLike]) -> None:
        """OFFSETs (cm) for patchable joints, written into the header at close."""
        for name, v in offsets.items():
            if name not in self._offset_at:
                raise ValueError(f"{name!r} was not opened as patchable")
            x, y, z = (float(c) for c in np.asarray(v, dtype=float).reshape(3))
            for c in (x, y, z):
                _fixed(c)  # fits, or a clear error now rather than at close
            self._offsets[name] = (x, y, z)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._file is None

    def write(self, frames: ArrayLike, texts: Mapping[int, Sequence[str]] | None = None
              ) -> None:
        """Append one frame (n_channels,) or several (F, n_channels), then flush;
        ``texts``: some columns' values as text, already made (:func:`format_rows`)."""
        if self._file is None:
            raise ValueError(f"BvhWriter for {self.path} is closed")
        values = check_frames(frames, self.armature)
        if not len(values):
            return
        self._file.write(format_rows(values, texts).encode("ascii"))
        self._flush()
        self.frames_written += len(values)

    def _flush(self) -> None:
        assert self._file is not None
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Patch the Frames: count in place and close the file (safe to call twice)."""
        if self._file is None:
            return
        f, self._file = self._file, None
        try:
            for name, values in self._offsets.items():
                f.seek(self._offset_at[name])
                f.write(" ".join(map(_fixed, values)).encode())
            field = self._count_field(self.frames_written)
            if len(field) == _COUNT_WIDTH:  # a count wider than the field stays at 0
                f.seek(self._count_at)
                f.write(field)
                f.flush()
                if self._fsync:
                    os.fsync(f.fileno())
        finally:
            f.close()
