"""Input limits: what a configuration file or a command-line value may be before anything reads
it further (docs/inputs.md).

Every file the flight stack reads (tunnel, scene, vehicle and mission YAML) goes through
:func:`read_text` and :func:`parse_yaml`: a regular file (not a directory, FIFO, device or socket)
of at most ``MAX_FILE_BYTES``, UTF-8 text without NUL bytes, YAML nested at most ``MAX_DEPTH``
deep with at most ``MAX_NODES`` nodes once aliases are expanded (a "billion laughs" file is refused
after reading a few hundred events, never expanded) and no scalar longer than ``MAX_SCALAR_CHARS``.
Each refusal is a :class:`ConfigError` naming the file. Values echoed into messages go through
:func:`shown`, and :func:`one_line` caps a whole message, so a rejected 10 MB value never reaches
the terminal.
"""
from __future__ import annotations

import argparse
import os
import stat
import sys
from typing import Any, NoReturn, Union

import yaml

from ._core import ConfigError

# The largest file in configs/ is under 2 KiB and a merged mission (fly --print-config) about
# 12 KiB; 1 MiB leaves room for generated tunnels with long profiles while bounding the read.
MAX_FILE_BYTES = 1 << 20
# The deepest real path is params.sim.simulator.sensors.imu.rate_hz (six levels); 32 is ample and
# keeps every recursive walk (YAML composer, pydantic, config.build) far from Python's limit.
MAX_DEPTH = 32
# Nodes after alias expansion: a 1 MiB file without aliases holds at most ~2e5 nodes ("[0,0,...]"),
# real files a few hundred.
MAX_NODES = 100_000
# A number needs < 30 characters and a path at most PATH_MAX (4096); longer scalars are refused
# before the YAML constructor converts them (a 10^6-digit integer costs seconds).
MAX_SCALAR_CHARS = 4096
MAX_PATH_CHARS = 4096
# Whole error messages and the values echoed in them.
MESSAGE_LIMIT = 400
SHOWN_LIMIT = 60

PathLike = Union[str, os.PathLike]


def clip(text: str, limit: int = SHOWN_LIMIT) -> str:
    """``text`` on one line (control characters escaped), cut to ``limit`` characters with a note
    of the full length."""
    flat = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text[: limit + 1])
    if len(text) > limit or len(flat) > limit:
        note = f"…({len(text)} chars)"
        return flat[: max(0, limit - len(note))] + note
    return flat


def shown(value: Any, limit: int = SHOWN_LIMIT) -> str:
    """``repr(value)`` for a message, never longer than about ``limit`` characters. Containers are
    described by type and size rather than rendered (their repr can be gigabytes)."""
    if isinstance(value, (dict, list, tuple, set)):
        if len(value) > 8:
            return f"a {type(value).__name__} of {len(value)} items"
        try:
            text = repr(value)
        except RecursionError:
            return f"a nested {type(value).__name__}"
        return clip(text, limit)
    if isinstance(value, str):
        return repr(clip(value, limit))
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of {len(str(value)) if value.bit_length() < 10000 else 'many'} digits"
    return clip(repr(value), limit)


def one_line(message: str) -> str:
    """A message for stderr: one line, at most ``MESSAGE_LIMIT`` characters."""
    return clip(str(message), MESSAGE_LIMIT)


def path_text(path: PathLike) -> str:
    return clip(os.fspath(path), 200)


def check_path(value: Any, what: str) -> str:
    """A file name from a file or the command line: a non-empty string without NUL bytes of at
    most ``MAX_PATH_CHARS``; ``what`` names it in the error."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise ConfigError(f"{what}: expected a file name, got {shown(value)}")
    if not value:
        raise ConfigError(f"{what}: empty file name")
    if "\0" in value:
        raise ConfigError(f"{what}: file name contains a NUL byte ({shown(value)})")
    if len(value) > MAX_PATH_CHARS:
        raise ConfigError(f"{what}: file name of {len(value)} characters (limit {MAX_PATH_CHARS})")
    return value


def read_bytes(path: PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Opened non-blocking (a FIFO neither blocks nor is read) and checked with ``fstat`` on the open
    descriptor, so a file swapped after a check is still the one examined.
    """
    name = path_text(path)
    check_path(path, name)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise ConfigError(f"{name}: cannot read file ({e.strerror or e})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{name}: is a directory, not a regular file")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                    or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "a special file")
            raise ConfigError(f"{name}: is {kind}, not a regular file")
        if st.st_size > limit:
            raise ConfigError(f"{name}: file of {st.st_size} bytes (limit {limit})")
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while total <= limit:  # /proc files report size 0: the read itself is capped
            chunk = os.read(fd, limit + 1 - total)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        data = b"".join(chunks)
    except OSError as e:
        raise ConfigError(f"{name}: cannot read file ({e.strerror or e})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ConfigError(f"{name}: file of more than {limit} bytes")
    return data


def read_text(path: PathLike) -> str:
    """The UTF-8 text of a regular file of at most ``MAX_FILE_BYTES`` (:func:`read_bytes`)."""
    name = path_text(path)
    data = read_bytes(path)
    if b"\0" in data:
        raise ConfigError(f"{name}: binary file (NUL byte at offset {data.index(0)}), not YAML text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{name}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})") from None


_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _check_events(text: str, name: str) -> None:
    """Depth, node count with aliases expanded, and scalar length, from the event stream alone
    (nothing is composed or constructed, so no limit can be exceeded while checking it)."""
    nodes = 0
    stack: list[tuple[Any, int, int]] = []  # (anchor, nodes before, depth) of open collections
    weight: dict[str, tuple[int, int]] = {}  # anchor -> (nodes, depth) of its expanded subtree
    depth_max_below: list[int] = []
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, yaml.ScalarEvent):
            if len(ev.value) > MAX_SCALAR_CHARS:
                line = ev.start_mark.line + 1 if ev.start_mark else 0
                raise ConfigError(f"{name}: a value of {len(ev.value)} characters at line {line} "
                                  f"(limit {MAX_SCALAR_CHARS})")
            nodes += 1
            if ev.anchor:
                weight[ev.anchor] = (1, 0)
            extra_depth = 0
        elif isinstance(ev, yaml.AliasEvent):
            if any(a == ev.anchor for a, _, _ in stack):
                line = ev.start_mark.line + 1 if ev.start_mark else 0
                raise ConfigError(f"{name}: alias *{clip(ev.anchor, 40)} inside its own anchor (a recursive "
                                  f"structure) at line {line}")
            n, d = weight.get(ev.anchor, (1, 0))
            nodes += n
            extra_depth = d
        elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            nodes += 1
            stack.append((ev.anchor, nodes - 1, len(stack) + 1))
            depth_max_below.append(0)
            if len(stack) > MAX_DEPTH:
                line = ev.start_mark.line + 1 if ev.start_mark else 0
                raise ConfigError(f"{name}: nested more than {MAX_DEPTH} levels deep (line {line})")
            continue
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            anchor, before, _ = stack.pop()
            below = depth_max_below.pop() + 1
            if anchor:
                weight[anchor] = (nodes - before, below)
            extra_depth = below
        else:
            continue
        if depth_max_below:
            depth_max_below[-1] = max(depth_max_below[-1], extra_depth)
        if len(stack) + extra_depth > MAX_DEPTH:
            raise ConfigError(f"{name}: nested more than {MAX_DEPTH} levels deep once aliases are expanded")
        if nodes > MAX_NODES:
            raise ConfigError(f"{name}: more than {MAX_NODES} YAML nodes"
                              + (" once aliases are expanded (aliases of aliases multiply)" if weight else ""))


def parse_yaml(text: str, name: str) -> Any:
    """The YAML document in ``text`` (read from the file ``name``), within the limits above."""
    try:
        _check_events(text, name)
        return yaml.load(text, Loader=_Loader)
    except ConfigError:
        raise
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None)
        raise ConfigError(f"{name}: not valid YAML{where}" + (f": {clip(problem, 80)}" if problem else "")) from None
    except (ValueError, OverflowError, TypeError, RecursionError) as e:  # a constructor's conversion
        raise ConfigError(f"{name}: not valid YAML ({clip(str(e), 80)})") from None


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line (``prog: message``, the value clipped) and exit 2,
    without the usage block."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(one_line(f"{self.prog}: {message} (see --help)") + "\n")
        raise SystemExit(2)
