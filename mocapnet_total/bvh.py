"""Reading and writing BVH files; the writing itself, the streaming writer for live
capture included, is :mod:`mocapnet_total.bvh_writer` (re-exported here).

The reader mirrors the file losslessly (each joint keeps its own channel order and its
End Site) and reports malformed input as :class:`~mocapnet_total.errors.BvhError` with
file, line and problem; it never loops on truncated input. A file killed midway by the
streaming writer loads its written frames (with a :class:`BvhFrameCountWarning`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mocapnet_total.armature import (
    CHANNEL_TYPES,
    Armature,
    Joint,
    default_armature,
)
from mocapnet_total.bvh_writer import (
    BvhWriter,
    check_frame_time,
    check_frames,
    format_header,
    format_rows,
)
from mocapnet_total.errors import BvhError, InputWarning
from mocapnet_total.textio import StrPath, finite_floats, format_number, read_bytes

__all__ = [
    "BvhFrameCountWarning",
    "BvhWriter",
    "Motion",
    "default_armature",
    "dumps",
    "format_header",
    "load",
    "loads",
    "save",
]


_KEYWORDS = frozenset({"ROOT", "JOINT", "End", "OFFSET", "CHANNELS", "{", "}", "MOTION"})


class BvhFrameCountWarning(InputWarning):
    """The Frames: count disagrees with the rows, or a cut-off last row was dropped."""


@dataclass(eq=False)
class Motion:
    """An armature plus its motion: ``frames`` is (F, n_channels) float64, degrees/cm."""

    armature: Armature
    frames: NDArray[np.float64]
    frame_time: float

    def __post_init__(self) -> None:
        self.frames = np.ascontiguousarray(self.frames, dtype=np.float64)
        if self.frames.ndim == 1 and self.frames.size == self.armature.n_channels:
            self.frames = self.frames[None]
        if self.frames.ndim != 2 or self.frames.shape[1] != self.armature.n_channels:
            raise ValueError(f"frames of shape {self.frames.shape} do not fit an armature "
                             f"with {self.armature.n_channels} channels")
        self.frame_time = float(self.frame_time)

    @property
    def channel_names(self) -> list[str]:
        """Column names, ``<joint>_<Channel>`` (e.g. ``eye.r_Xrotation``)."""
        return self.armature.channel_names

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.frames.shape[0])

    def column(self, name: str) -> int:
        """Column index of channel ``name``; ChannelNotFoundError (a KeyError) if absent."""
        return self.armature.channel_index(name)

    def channel(self, name: str) -> NDArray[np.float64]:
        """The values (F,) of channel ``name`` (a view into ``frames``)."""
        return self.frames[:, self.column(name)]


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------

def load(path: StrPath) -> Motion:
    """Read a BVH file. Raises BvhError (with file and line) for malformed input."""
    data = read_bytes(path, BvhError)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    motion, note = _parse(text, str(path))
    if note:
        warnings.warn(note, BvhFrameCountWarning, stacklevel=2)
    return motion


def loads(text: str, source: StrPath | None = None) -> Motion:
    """Parse BVH text; ``source`` names the file in errors and warnings."""
    motion, note = _parse(text, "<string>" if source is None else str(source))
    if note:
        warnings.warn(note, BvhFrameCountWarning, stacklevel=2)
    return motion


def _parse(text: str, where: str) -> tuple[Motion, str | None]:
    """The motion, and the frame-count warning to issue (if any)."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    ends_with_newline = lines[-1] == ""
    if ends_with_newline:
        lines.pop()
    if not any(line.strip() for line in lines):
        raise BvhError("empty file, expected HIERARCHY", where, 1)
    armature, motion_line = _parse_hierarchy(lines, where)
    return _parse_motion(lines, motion_line, armature, where, ends_with_newline)


class _Tokens:
    """Header tokens with their line numbers; every read either advances or raises."""

    def __init__(self, lines: list[str], where: str) -> None:
        self.where = where
        self.items: list[tuple[str, int]] = []  # (token, line number)
        for n, line in enumerate(lines, start=1):
            words = line.split()
            self.items.extend((w, n) for w in words)
            if words and words[0] == "MOTION":
                break
        self.last_line = max(1, self.items[-1][1] if self.items else 1)
        self.pos = 0

    @property
    def exhausted(self) -> bool:
        return self.pos >= len(self.items)

    def error(self, problem: str, line: int | None = None) -> BvhError:
        return BvhError(problem, self.where, self.last_line if line is None else line)

    def next(self, expected: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"file ends inside the header (truncated?): expected {expected}")
        tok, line = self.items[self.pos]
        self.pos += 1
        return tok, line

    def rest_of_line(self, line: int) -> list[str]:
        """The remaining tokens on ``line`` (used for joint names, which may hold spaces)."""
        out = []
        while self.pos < len(self.items) and self.items[self.pos][1] == line:
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            if "_" in tok:  # float() takes '1_0'; BVH does not
                raise ValueError(tok)
            value = float(tok)
        except ValueError:
            raise self.error(f"expected {what}, found {tok!r}", line) from None
        if not np.isfinite(value):
            raise self.error(f"{what} is not finite: {tok!r}", line)
        return value


@dataclass
class _OpenJoint:
    name: str
    parent: str | None
    line: int
    offset: tuple[float, float, float] | None = None
    channels: tuple[str, ...] | None = None
    end_site: tuple[float, float, float] | None = None


def _parse_hierarchy(lines: list[str], where: str) -> tuple[Armature, int]:
    """Parse HIERARCHY … up to MOTION; returns the armature and MOTION's line number."""
    toks = _Tokens(lines, where)
    tok, line = toks.next("HIERARCHY")
    if tok != "HIERARCHY":
        raise toks.error(f"expected HIERARCHY, found {tok!r}", line)
    records: list[_OpenJoint] = []  # file order
    names: dict[str, int] = {}  # joint name -> line it was declared on
    stack: list[_OpenJoint] = []
    in_end_site: int | None = None  # line of the open End Site block
    end_site_offset: tuple[float, float, float] | None = None

    def open_joint(keyword: str, line: int) -> None:
        words = toks.rest_of_line(line)
        has_brace = bool(words) and words[-1] == "{"
        if has_brace:
            words.pop()
        name = " ".join(words)
        if not name:
            raise toks.error(f"{keyword} without a joint name", line)
        if "{" in name or "}" in name:
            raise toks.error(f"joint name {name!r} holds a brace", line)
        if name in names:
            raise toks.error(f"joint name {name!r} used twice (first at line {names[name]})",
                             line)
        if not has_brace:
            brace, bline = toks.next(f"'{{' after {keyword} {name}")
            if brace != "{":
                raise toks.error(f"expected '{{' after {keyword} {name}, found {brace!r}", bline)
        parent = stack[-1].name if stack else None
        joint = _OpenJoint(name, parent, line)
        names[name] = line
        records.append(joint)
        stack.append(joint)

    def offset(line: int) -> tuple[float, float, float]:
        return (toks.number("OFFSET x"), toks.number("OFFSET y"), toks.number("OFFSET z"))

    while True:
        if toks.exhausted:
            if stack or in_end_site is not None:
                where_open = (f"End Site (line {in_end_site})" if in_end_site is not None
                              else f"joint {stack[-1].name!r} (line {stack[-1].line})")
                raise toks.error(f"file ends inside {where_open}: truncated header?")
            raise toks.error("no MOTION section after the hierarchy (truncated file?)")
        tok, line = toks.next("ROOT or MOTION")
        if in_end_site is not None:
            if tok == "OFFSET" and end_site_offset is None:
                end_site_offset = offset(line)
            elif tok == "}":
                if end_site_offset is None:
                    raise toks.error("End Site without OFFSET", line)
                stack[-1].end_site = end_site_offset
                in_end_site, end_site_offset = None, None
            elif tok == "MOTION":
                raise toks.error(f"MOTION inside the End Site opened at line {in_end_site} "
                                 "(unbalanced braces)", line)
            else:
                raise toks.error(f"unexpected {tok!r} in End Site (expected OFFSET or '}}')",
                                 line)
            continue
        if not stack:
            if tok == "ROOT":
                open_joint("ROOT", line)
            elif tok == "MOTION":
                if not records:
                    raise toks.error("no ROOT joint before MOTION", line)
                break
            elif tok == "}":
                raise toks.error("unbalanced '}' (no joint is open)", line)
            elif tok in ("JOINT", "End"):
                raise toks.error(f"{tok} outside a ROOT block (unbalanced braces?)", line)
            else:
                raise toks.error(f"expected ROOT or MOTION, found {tok!r}", line)
            continue
        joint = stack[-1]
        if tok == "OFFSET":
            if joint.offset is not None:
                raise toks.error(f"second OFFSET in joint {joint.name!r}", line)
            joint.offset = offset(line)
        elif tok == "CHANNELS":
            if joint.channels is not None:
                raise toks.error(f"second CHANNELS in joint {joint.name!r}", line)
            joint.channels = _channels(toks, joint.name, line)
        elif tok == "JOINT":
            open_joint("JOINT", line)
        elif tok == "End":
            site, sline = toks.next("'Site' after End")
            if site != "Site":
                raise toks.error(f"expected 'End Site', found 'End {site}'", sline)
            if joint.end_site is not None:
                raise toks.error(f"second End Site in joint {joint.name!r}", line)
            brace, bline = toks.next("'{' after End Site")
            if brace != "{":
                raise toks.error(f"expected '{{' after End Site, found {brace!r}", bline)
            in_end_site = line
        elif tok == "}":
            if joint.offset is None:
                raise toks.error(f"joint {joint.name!r} (line {joint.line}) has no OFFSET", line)
            stack.pop()
        elif tok == "MOTION":
            raise toks.error(f"MOTION while joint {joint.name!r} (line {joint.line}) is still "
                             "open (unbalanced braces)", line)
        else:
            raise toks.error(f"unexpected {tok!r} in joint {joint.name!r} (expected OFFSET, "
                             "CHANNELS, JOINT, End Site or '}')", line)

    joints = [Joint(name=r.name, parent=r.parent, channels=r.channels or (),
                    offset=r.offset, end_site=r.end_site)  # type: ignore[arg-type]
              for r in records]
    try:
        armature = Armature(joints)
    except ValueError as e:  # the checks above should leave nothing for this to find
        raise BvhError(str(e), where, line) from e
    return armature, line


def _channels(toks: _Tokens, joint: str, line: int) -> tuple[str, ...]:
    tok, cline = toks.next("the number of channels")
    try:
        count = int(tok)
    except ValueError:
        raise toks.error(f"CHANNELS needs a count, found {tok!r}", cline) from None
    if count < 0:
        raise toks.error(f"negative channel count {count}", cline)
    channels: list[str] = []
    for _ in range(count):
        tok, cline = toks.next(f"{count} channel names")
        if tok in _KEYWORDS:
            raise toks.error(f"CHANNELS {count} of joint {joint!r} lists only {len(channels)} "
                             f"channel names", cline)
        if tok not in CHANNEL_TYPES:
            raise toks.error(f"unknown channel {tok!r} in joint {joint!r} "
                             f"(expected one of {', '.join(CHANNEL_TYPES)})", cline)
        if tok in channels:
            raise toks.error(f"channel {tok!r} listed twice in joint {joint!r}", cline)
        channels.append(tok)
    return tuple(channels)


def _parse_motion(lines: list[str], motion_line: int, armature: Armature, where: str,
                  ends_with_newline: bool) -> tuple[Motion, str | None]:
    """Parse Frames:, Frame Time: and the rows after MOTION (line ``motion_line``)."""
    n = motion_line  # index of the line after MOTION
    if lines[motion_line - 1].split() != ["MOTION"]:
        raise BvhError("unexpected text after MOTION", where, motion_line)

    def next_line(expected: str) -> tuple[str, int]:
        nonlocal n
        while n < len(lines) and not lines[n].strip():
            n += 1
        if n >= len(lines):
            raise BvhError(f"file ends after MOTION: expected {expected}", where, len(lines))
        n += 1
        return lines[n - 1], n

    text, line = next_line("'Frames: <count>'")
    head, _, value = text.partition(":")
    if head.strip() != "Frames" or not value.strip():
        raise BvhError(f"expected 'Frames: <count>', found {text.strip()!r}", where, line)
    try:
        declared = int(value)
    except ValueError:
        raise BvhError(f"frame count is not a whole number: {value.strip()!r}",
                       where, line) from None
    if declared < 0:
        raise BvhError(f"negative frame count {declared}", where, line)

    text, line = next_line("'Frame Time: <seconds>'")
    head, _, value = text.partition(":")
    if head.split() != ["Frame", "Time"] or not value.strip():
        raise BvhError(f"expected 'Frame Time: <seconds>', found {text.strip()!r}", where, line)
    try:
        frame_time = float(value)
    except ValueError:
        raise BvhError(f"frame time is not a number: {value.strip()!r}", where, line) from None
    if not np.isfinite(frame_time) or frame_time < 0:
        raise BvhError(f"frame time must be a non-negative number, got {frame_time}",
                       where, line)

    # (1-based line number, values) of each non-blank line; lines[n] is line n + 1
    split = ((i, row.split()) for i, row in enumerate(lines[n:], start=n + 1))
    rows = [(i, words) for i, words in split if words]
    width = armature.n_channels
    if width == 0:  # rows of no values are blank lines: only the header can count them
        if rows:
            raise BvhError(f"motion row has {len(rows[0][1])} values, expected 0",
                           where, rows[0][0])
        return Motion(armature, np.zeros((declared, 0)), frame_time), None
    notes: list[str] = []
    if rows and not ends_with_newline and rows[-1][0] == len(lines):
        # The last line has no newline: a capture killed mid-write leaves such a line,
        # possibly cut inside a number. Keep it only when it is complete and the header's
        # count (patched on a clean close) says it belongs.
        last, words = rows[-1]
        if len(words) != width or declared != len(rows):
            rows.pop()
            notes.append(f"dropped the unterminated last line {last} (file cut off while "
                         "being written?)")
    for i, words in rows:
        if len(words) != width:
            raise BvhError(f"motion row has {len(words)} values, expected {width}", where, i)
    # float() also takes '1_000'; BVH does not, so such rows go through the strict scan.
    strict = any("_" in line for line in lines[n:])
    frames = _to_floats(rows, width, where, strict)
    if declared != len(rows):
        notes.insert(0, f"header says Frames: {declared} but {len(rows)} complete frame rows "
                        f"follow; using {len(rows)}")
    note = f"{where}: {'; '.join(notes)}" if notes else None
    return Motion(armature, frames, frame_time), note


def _to_floats(rows: list[tuple[int, list[str]]], width: int, where: str,
               strict: bool = False) -> NDArray[np.float64]:
    """Convert the row tokens in one vectorised call; a slow scan only to name a bad one."""
    if not strict:
        values = finite_floats([w for _, words in rows for w in words], (len(rows), width))
        if values is not None:
            return values
    for i, words in rows:
        for k, w in enumerate(words, start=1):
            try:
                if "_" in w:
                    raise ValueError(w)
                ok = np.isfinite(float(w))
            except ValueError:
                raise BvhError(f"non-numeric value {w!r} (value {k} of {width})",
                               where, i) from None
            if not ok:
                raise BvhError(f"non-finite value {w!r} (value {k} of {width})", where, i)
    return np.array([words for _, words in rows], dtype=np.float64).reshape(len(rows), width)


# --------------------------------------------------------------------------------------
# Writing whole files (the text itself: bvh_writer)
# --------------------------------------------------------------------------------------

def dumps(motion: Motion) -> str:
    """The whole BVH file as text."""
    frames = check_frames(motion.frames, motion.armature)
    return (format_header(motion.armature) + "MOTION\n" + f"Frames: {len(frames)}\n"
            + f"Frame Time: {format_number(check_frame_time(motion.frame_time))}\n"
            + format_rows(frames))


def save(path: StrPath, motion: Motion) -> None:
    """Write ``motion`` to ``path`` (numbers round-trip exactly through :func:`load`)."""
    Path(path).write_bytes(dumps(motion).encode("utf-8"))
