"""python -m dapcf.report LOG.mcap --out flight.html — a flight log as one self-contained web page.

The page opens in any browser with no network (plotly's JavaScript is inlined): a 3-D view of the
tunnel's walls with the flown path coloured by speed, the reference, the map points and markers
for collisions, refusals and supervisor events; time plots on one shared time axis (speed and
v_max, d(t) and d_p, estimated against true force per axis, clearance, tracking and odometry
error, mission phase); the summary derived from the log, its provenance records and its events.
``fly --report`` and ``experiments --report`` write the same kind of page; the batch page holds the
results tables and interactive versions of the figures.

The tunnel surface comes from the world geometry (``--tunnel`` / ``--tunnel-file``, or the world
that ``fly`` flew) sampled along the centre line, else from the tunnel outline that the log's
/world/scene holds.
Exit status: 0 page written, 2 bad input (missing, unreadable or non-MCAP file, bad option).
"""
from __future__ import annotations

import argparse
import html
import json
import math
import os
import re
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np

MCAP_MAGIC = b"\x89MCAP0\r\n"
DEFAULT_MAP_POINTS = 6000     # map points kept on the page (an even subsample of the last map)
DEFAULT_PATH_POINTS = 4000    # samples of the 3-D flown path
TUNNEL_STEP_M = 0.05          # centre-line sampling of the tunnel mesh (world geometry)
ROUTINE_PLANNER = re.compile(r"^(planned|replanned|retimed) \(ok")
COLLISION_AT = re.compile(r"collision at \(\s*([-+0-9.eE]+),\s*([-+0-9.eE]+),\s*([-+0-9.eE]+)\)")
REFUSAL = re.compile(r"^no passage\b")          # the supervisor's decision to refuse a passage
REFUSED = re.compile(r"refus", re.IGNORECASE)   # its later events and the final reason
# What the issue asks the log to say of how a flight was made (shown as missing when absent).
PROVENANCE_KEYS = ("seed", "params", "vehicle", "controller", "tunnel", "commit", "build", "cpu")


class ReportError(Exception):
    """Bad input for a report (missing or unreadable log, unwritable page): one line."""


# --- protobuf messages, decoded with the schema that the log itself carries ---------------------
# Foxglove's channels are protobuf; each MCAP schema record holds its FileDescriptorSet. The
# decoder reads that descriptor (wire format and descriptor.proto field numbers are fixed by
# the protobuf spec), so it follows the log's own schemas rather than a compiled copy.

def _varint(b: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        c = b[i]
        i += 1
        result |= (c & 0x7F) << shift
        if not c & 0x80:
            return result, i
        shift += 7
        if shift > 70:
            raise ValueError("protobuf: varint too long")


def _wire(b: bytes):
    """(field number, wire type, raw value) of every field of one message."""
    i, n = 0, len(b)
    while i < n:
        key, i = _varint(b, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _varint(b, i)
        elif wt == 1:
            v, i = b[i:i + 8], i + 8
        elif wt == 2:
            ln, i = _varint(b, i)
            v, i = b[i:i + ln], i + ln
        elif wt == 5:
            v, i = b[i:i + 4], i + 4
        else:
            raise ValueError(f"protobuf: wire type {wt} not supported")
        if i > n:
            raise ValueError("protobuf: truncated message")
        yield num, wt, v


_FIXED = {1: "<d", 2: "<f", 6: "<Q", 7: "<I", 15: "<i", 16: "<q"}   # descriptor type → struct format
_VARINT_TYPES = {3, 4, 5, 8, 13, 14, 17, 18}
_DEFAULTS = {8: False, 9: "", 12: b""}


class ProtoSchemas:
    """Message types of one or more FileDescriptorSets; ``decode(type, bytes)`` → dict."""

    def __init__(self) -> None:
        self.messages: dict[str, dict[int, tuple]] = {}   # full name → {number: (name, type, repeated, type_name)}
        self.enums: dict[str, dict[int, str]] = {}

    def add_descriptor_set(self, data: bytes) -> None:
        for num, _wt, f in _wire(data):
            if num == 1:
                self._add_file(f)

    def _add_file(self, b: bytes) -> None:
        package, msgs, enums = "", [], []
        for num, _wt, v in _wire(b):
            if num == 2:
                package = bytes(v).decode()
            elif num == 4:
                msgs.append(v)
            elif num == 5:
                enums.append(v)
        prefix = f".{package}" if package else ""
        for m in msgs:
            self._add_message(prefix, m)
        for e in enums:
            self._add_enum(prefix, e)

    def _add_enum(self, prefix: str, b: bytes) -> None:
        name, values = "", {}
        for num, _wt, v in _wire(b):
            if num == 1:
                name = bytes(v).decode()
            elif num == 2:
                vn, vi = "", 0
                for n2, _w2, v2 in _wire(v):
                    if n2 == 1:
                        vn = bytes(v2).decode()
                    elif n2 == 2:
                        vi = v2 - (1 << 64) if v2 >= 1 << 63 else v2
                values[vi] = vn
        self.enums[f"{prefix}.{name}"] = values

    def _add_message(self, prefix: str, b: bytes) -> None:
        name, fields, nested, enums = "", {}, [], []
        for num, _wt, v in _wire(b):
            if num == 1:
                name = bytes(v).decode()
            elif num == 2:
                fname, fnum, label, ftype, tname = "", 0, 1, 0, ""
                for n2, _w2, v2 in _wire(v):
                    if n2 == 1:
                        fname = bytes(v2).decode()
                    elif n2 == 3:
                        fnum = v2
                    elif n2 == 4:
                        label = v2
                    elif n2 == 5:
                        ftype = v2
                    elif n2 == 6:
                        tname = bytes(v2).decode()
                fields[fnum] = (fname, ftype, label == 3, tname)
            elif num == 3:
                nested.append(v)
            elif num == 4:
                enums.append(v)
        full = f"{prefix}.{name}"
        self.messages[full] = fields
        for m in nested:
            self._add_message(full, m)
        for e in enums:
            self._add_enum(full, e)

    def decode(self, type_name: str, b: bytes) -> dict:
        full = type_name if type_name.startswith(".") else "." + type_name
        fields = self.messages.get(full)
        if fields is None:
            raise ValueError(f"protobuf: unknown message type {type_name}")
        out: dict[str, Any] = {}
        for _num, (fname, ftype, rep, tname) in fields.items():
            if rep:
                out[fname] = []
            elif ftype in (11, 10):
                out[fname] = None
            elif ftype == 14:
                out[fname] = self.enums.get(tname, {}).get(0, 0)
            else:
                out[fname] = _DEFAULTS.get(ftype, 0.0 if ftype in (1, 2) else 0)
        for num, wt, v in _wire(b):
            spec = fields.get(num)
            if spec is None:
                continue
            fname, ftype, rep, tname = spec
            if wt == 2 and ftype not in (9, 11, 12, 10):   # packed repeated scalars
                vals = list(self._packed(ftype, tname, v))
            else:
                vals = [self._scalar(ftype, tname, wt, v)]
            if rep:
                out[fname].extend(vals)
            else:
                out[fname] = vals[-1]
        return out

    def _packed(self, ftype: int, tname: str, b: bytes):
        if ftype in _FIXED:
            fmt = _FIXED[ftype]
            size = struct.calcsize(fmt)
            for k in range(0, len(b), size):
                yield struct.unpack(fmt, b[k:k + size])[0]
            return
        i = 0
        while i < len(b):
            v, i = _varint(b, i)
            yield self._from_varint(ftype, tname, v)

    def _from_varint(self, ftype: int, tname: str, v: int):
        if ftype == 8:
            return bool(v)
        if ftype in (17, 18):
            return (v >> 1) ^ -(v & 1)
        if ftype in (3, 5, 14) and v >= 1 << 63:
            v -= 1 << 64
        if ftype == 14:
            return self.enums.get(tname, {}).get(v, v)
        return v

    def _scalar(self, ftype: int, tname: str, wt: int, v):
        if ftype == 11:
            return self.decode(tname, v)
        if ftype == 9:
            return bytes(v).decode("utf-8", "replace")
        if ftype == 12:
            return bytes(v)
        if ftype in _FIXED:
            return struct.unpack(_FIXED[ftype], v)[0]
        if ftype in _VARINT_TYPES:
            return self._from_varint(ftype, tname, v)
        raise ValueError(f"protobuf: field type {ftype} not supported")


# --- the log ---------------------------------------------------------------------------------------

@dataclass
class Event:
    t_s: float
    source: str
    level: str
    text: str


@dataclass
class FlightData:
    """What a flight log holds, as arrays on the telemetry's time base."""
    path: Path
    size_bytes: int
    library: str = ""
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    telemetry: dict = field(default_factory=dict)       # name → array (n,) or (n, k)
    phase: list = field(default_factory=list)
    p_true: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    p_est: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    p_ref: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    events: list = field(default_factory=list)
    map_t_s: Optional[float] = None
    map_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    map_snapshots: int = 0
    plans: list = field(default_factory=list)            # (t, (n, 3) points)
    scene_lines: list = field(default_factory=list)      # (n, 3) arrays
    scene_boxes: list = field(default_factory=list)      # (centre, size)
    metadata: dict = field(default_factory=dict)         # record name → {key: value}
    counts: dict = field(default_factory=dict)           # topic → messages
    truncated: Optional[str] = None                      # why reading stopped early


def _quat_rotate(q: Mapping, pts: np.ndarray) -> np.ndarray:
    w, x, y, z = (float(q.get(k, 0.0)) for k in ("w", "x", "y", "z"))
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return pts
    w, x, y, z = w / n, x / n, y / n, z / n
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return pts @ R.T


def _apply_pose(pose: Optional[Mapping], pts: np.ndarray) -> np.ndarray:
    if not pose:
        return pts
    if pose.get("orientation"):
        pts = _quat_rotate(pose["orientation"], pts)
    p = pose.get("position") or {}
    return pts + np.array([float(p.get(k, 0.0)) for k in "xyz"])


def _xyz(v: Mapping) -> list:
    return [float(v.get(k, 0.0)) for k in "xyz"]


_NUMERIC = {"UINT8": "u1", "INT8": "i1", "UINT16": "<u2", "INT16": "<i2", "UINT32": "<u4", "INT32": "<i4",
            "FLOAT32": "<f4", "FLOAT64": "<f8"}


def _cloud_points(msg: Mapping) -> np.ndarray:
    offs = {f["name"]: (f["offset"], _NUMERIC.get(str(f["type"]))) for f in msg["fields"]}
    stride, data = int(msg["point_stride"]), msg["data"]
    if stride <= 0 or not all(k in offs and offs[k][1] for k in "xyz"):
        return np.zeros((0, 3))
    n = len(data) // stride
    raw = np.frombuffer(data[:n * stride], dtype=np.uint8).reshape(n, stride)
    cols = [raw[:, o:o + np.dtype(dt).itemsize].copy().view(dt).reshape(n).astype(float)
            for o, dt in (offs[k] for k in "xyz")]
    return _apply_pose(msg.get("pose"), np.stack(cols, axis=1))


def check_log_file(path: os.PathLike | str) -> Path:
    p = Path(path)
    if not p.exists():
        raise ReportError(f"{p}: no such file")
    if not p.is_file():
        raise ReportError(f"{p}: not a file")
    try:
        with open(p, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as e:
        raise ReportError(f"{p}: {e.strerror or e}") from None
    if head != MCAP_MAGIC:
        raise ReportError(f"{p}: not an MCAP file")
    return p


def read_flight(path: os.PathLike | str) -> FlightData:
    """Read a DAPCF flight log (also one cut short: everything up to the damage is kept)."""
    from mcap import records as R
    from mcap.stream_reader import StreamReader

    p = check_log_file(path)
    data = FlightData(path=p, size_bytes=p.stat().st_size)
    protos = ProtoSchemas()
    schemas, channels = {}, {}
    raw: dict[str, list] = {}
    with open(p, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, R.Header):
                    data.library = rec.library
                elif isinstance(rec, R.Schema):
                    schemas[rec.id] = rec
                    if rec.encoding == "protobuf":
                        protos.add_descriptor_set(rec.data)
                elif isinstance(rec, R.Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, R.Message):
                    ch = channels.get(rec.channel_id)
                    if ch is not None:
                        raw.setdefault(ch.topic, []).append((rec.log_time, ch, rec.data))
                elif isinstance(rec, R.Metadata):
                    data.metadata[rec.name] = dict(rec.metadata)
        except Exception as e:  # a log cut short (crash, kill -9): keep what was read
            data.truncated = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    data.counts = {k: len(v) for k, v in sorted(raw.items())}
    if "/telemetry" not in raw:
        raise ReportError(f"{p}: holds no DAPCF flight (no /telemetry messages)")

    def decoded(topic: str):
        for t_ns, ch, payload in sorted(raw.get(topic, []), key=lambda r: r[0]):
            sc = schemas.get(ch.schema_id)
            try:
                if ch.message_encoding == "json":
                    yield t_ns, json.loads(payload)
                elif ch.message_encoding == "protobuf" and sc is not None:
                    yield t_ns, protos.decode(sc.name, payload)
            except (ValueError, KeyError, UnicodeDecodeError):
                continue

    tel = list(decoded("/telemetry"))
    t_ns = np.array([t for t, _ in tel], dtype=np.int64)
    data.t_s = t_ns * 1e-9
    data.phase = [m.get("phase", "") for _, m in tel]
    keys = []
    for _, m in tel:
        for k, v in m.items():
            if k not in keys and k != "phase":
                keys.append(k)
    for k in keys:
        vals = [m.get(k) for _, m in tel]
        width = max((len(v) for v in vals if isinstance(v, list)), default=0)
        if width:
            arr = np.full((len(vals), width), np.nan)
            for i, v in enumerate(vals):
                if isinstance(v, list):
                    arr[i, :len(v)] = [np.nan if x is None else float(x) for x in v]
        else:
            arr = np.array([np.nan if not isinstance(v, (int, float)) else float(v) for v in vals])
        data.telemetry[k] = arr

    def poses(topic: str) -> np.ndarray:
        out = np.full((len(t_ns), 3), np.nan)
        for tn, m in decoded(topic):
            i = int(np.searchsorted(t_ns, tn))
            if i < len(t_ns) and t_ns[i] == tn and m.get("pose"):
                out[i] = _xyz(m["pose"].get("position") or {})
        return out

    data.p_true, data.p_est, data.p_ref = (poses(k) for k in ("/vehicle/pose", "/vehicle/pose_estimate",
                                                              "/reference/pose"))
    for tn, m in decoded("/supervisor/events"):
        data.events.append(Event(tn * 1e-9, m.get("name", ""), str(m.get("level", "")), m.get("message", "")))
    for tn, m in decoded("/map/points"):
        data.map_snapshots += 1
        data.map_t_s, data.map_points = tn * 1e-9, _cloud_points(m)
    for tn, m in decoded("/planner/path"):
        for e in m.get("entities", []):
            for ln in e.get("lines", []):
                pts = np.array([_xyz(q) for q in ln.get("points", [])]).reshape(-1, 3)
                data.plans.append((tn * 1e-9, _apply_pose(ln.get("pose"), pts)))
    for _tn, m in decoded("/world/scene"):
        for e in m.get("entities", []):
            for ln in e.get("lines", []):
                pts = np.array([_xyz(q) for q in ln.get("points", [])]).reshape(-1, 3)
                data.scene_lines.append(_apply_pose(ln.get("pose"), pts))
            for c in e.get("cubes", []):
                centre = _apply_pose(c.get("pose"), np.zeros((1, 3)))[0]
                data.scene_boxes.append((centre, np.array(_xyz(c.get("size") or {}))))
    return data


# --- what the log says of the flight ------------------------------------------------------------

def _window(events: Sequence[Event], start: str, end: str) -> tuple[float, float]:
    t0 = next((e.t_s for e in events if start in e.text), math.nan)
    t1 = next((e.t_s for e in events if end in e.text and e.t_s >= (t0 if math.isfinite(t0) else 0.0)), math.nan)
    return t0, t1


def _fin(x) -> Optional[float]:
    x = float(x)
    return x if math.isfinite(x) else None


def flight_outcome(d: FlightData) -> dict:
    """Success, reason, collisions and refusals, from the supervisor's events."""
    final = next((e for e in reversed(d.events) if e.source == "supervisor" and
                  (e.text.startswith("done: ") or e.text.startswith("abort: "))), None)
    if final is None:
        reason = "the log ends without the flight's outcome" + (" (truncated log)" if d.truncated else "")
        success, aborted = False, False
    else:
        aborted = final.text.startswith("abort: ")
        reason = final.text.split(": ", 1)[1]
        success = not aborted and reason in ("mission complete", "trajectory complete")
    # The abort message carries the simulator's contact point; the phase change only says
    # "collision" (used when no abort message made it into the log).
    merged = [{"t_s": e.t_s, "point": [float(x) for x in m.groups()], "text": e.text}
              for e in d.events for m in [COLLISION_AT.search(e.text)] if m]
    if not merged:
        merged = [{"t_s": e.t_s, "point": None, "text": e.text} for e in d.events
                  if e.text.endswith("-> aborted: collision")]
    for c in merged:
        if c["point"] is None:
            c["point"] = _position_at(d, c["t_s"])
    decided = [e for e in d.events if REFUSAL.search(e.text)]
    if not decided:  # a refusal whose decision event is not in the log: its first mention
        decided = [e for e in d.events if REFUSED.search(e.text)][:1]
    refusals = [{"t_s": e.t_s, "text": e.text, "point": _position_at(d, e.t_s)} for e in decided]
    refused = final is not None and reason.startswith("refused")
    return {"success": success, "aborted": aborted, "refused": refused, "reason": reason, "collisions": merged,
            "refusals": refusals}


def outcome_word(outcome: Mapping) -> str:
    return "success" if outcome["success"] else "REFUSED" if outcome.get("refused") else "FAILED"


def _position_at(d: FlightData, t: float) -> Optional[list]:
    p = np.where(np.isfinite(d.p_true[:, :1]), d.p_true, d.p_est)
    ok = np.isfinite(p[:, 0])
    if not ok.any():
        return None
    i = int(np.argmin(np.abs(np.where(ok, d.t_s, np.inf) - t)))
    return p[i].tolist()


def log_summary(d: FlightData, outcome: Mapping) -> dict:
    """The flight's figures as the log gives them (tunnel metrics over the traverse)."""
    tel = d.telemetry
    t_in, t_out = _window(d.events, "entered the tunnel", "left the tunnel")
    speed = tel.get("speed_m_s", np.full(len(d.t_s), np.nan))
    dist = tel.get("disturbance", np.full(len(d.t_s), np.nan))
    inside = (d.t_s >= t_in) & (d.t_s <= t_out) if math.isfinite(t_in) and math.isfinite(t_out) else \
        ((d.t_s >= t_in) if math.isfinite(t_in) else np.zeros(len(d.t_s), bool))
    err = tel.get("tracking_error_m", np.full(len(d.t_s), np.nan))
    odo = np.linalg.norm(d.p_est - d.p_true, axis=1) if len(d.t_s) else np.zeros(0)

    def agg(fn, a):
        a = np.asarray(a, float)
        a = a[np.isfinite(a)]
        return _fin(fn(a)) if len(a) else None

    return {
        "outcome": outcome_word(outcome),
        "reason": outcome["reason"],
        "flight_time_s": _fin(d.t_s[-1]) if len(d.t_s) else None,
        "tunnel_duration_s": _fin(t_out - t_in),
        "avg_speed_in_tunnel_m_s": agg(np.mean, speed[inside]),
        "max_speed_in_tunnel_m_s": agg(np.max, speed[inside]),
        "max_speed_m_s": agg(np.max, speed),
        "avg_disturbance_in_tunnel": agg(np.mean, dist[inside]),
        "min_clearance_m": agg(np.min, tel.get("clearance_m", [])),
        "tracking_rmse_m": agg(lambda a: math.sqrt(float(np.mean(a * a))), err),
        "max_tracking_error_m": agg(np.max, err),
        "max_odometry_error_m": agg(np.max, odo),
        "collisions": len(outcome["collisions"]),
        "refusals": len(outcome["refusals"]),
        "plans": sum(1 for e in d.events if e.source == "planner" and ROUTINE_PLANNER.match(e.text)),
        "supervisor_events": sum(1 for e in d.events if e.source != "planner"),
        "fallback_controller_samples": int(np.nansum(tel.get("fallback_controller", [0]))),
        "max_mpc_solve_ms": agg(np.max, tel.get("mpc_solve_ms", [])),
    }


def world_name(d: FlightData) -> Optional[str]:
    for e in d.events:
        m = re.match(r"mission start: (?:tunnel|trajectory) (.+)$", e.text)
        if m:
            return m.group(1)
    return None


def provenance(d: FlightData, given: Optional[Mapping] = None) -> tuple[dict, list, list]:
    """(what the log and the caller say of how the flight was made, what the log itself does not
    say, what nobody said)."""
    have: dict = {}
    for name, rec in d.metadata.items():
        for k, v in rec.items():
            have[f"{name}.{k}" if len(d.metadata) > 1 else k] = v
    if d.library:
        have["log writer"] = d.library
    name = world_name(d)
    if name:
        have["world (mission start event)"] = name
    in_log = " ".join(list(have) + list(d.metadata)).lower()
    not_in_log = [k for k in PROVENANCE_KEYS if k not in in_log]
    for k, v in (given or {}).items():
        have.setdefault(k, v)
    said = " ".join(have).lower()
    unknown = [k for k in PROVENANCE_KEYS if k not in said]
    return have, not_in_log, unknown


# --- geometry --------------------------------------------------------------------------------------

def tube_mesh(rings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the walls through consecutive cross-section polygons
    ``rings`` (n, k, 3); the ends stay open (the tunnel's mouths)."""
    n, k, _ = rings.shape
    verts = rings.reshape(-1, 3)
    tris = []
    for i in range(n - 1):
        for j in range(k):
            a, b = i * k + j, i * k + (j + 1) % k
            c, e = a + k, b + k
            tris += [(a, b, c), (b, e, c)]
    return verts, np.array(tris, dtype=np.int64).reshape(-1, 3)


def tunnel_rings_from_world(world, step_m: float = TUNNEL_STEP_M) -> Optional[np.ndarray]:
    """Cross-section rectangles along the centre line (the convention of flightlog.write_scene)."""
    if not world.has_tunnel:
        return None
    L = world.tunnel_length
    rings = []
    for s in np.linspace(0.0, L, max(2, int(math.ceil(L / step_m)) + 1)):
        c = np.asarray(world.centerline_point(s), float)
        tan = np.asarray(world.centerline_tangent(s), float)
        w, h = world.cross_section_size(s)
        left = np.cross([0.0, 0.0, 1.0], tan)
        left /= np.linalg.norm(left)
        up = np.cross(tan, left)
        rings.append([c + 0.5 * w * left - 0.5 * h * up, c - 0.5 * w * left - 0.5 * h * up,
                      c - 0.5 * w * left + 0.5 * h * up, c + 0.5 * w * left + 0.5 * h * up])
    return np.array(rings)


def tunnel_rings_from_scene(lines: Sequence[np.ndarray]) -> Optional[np.ndarray]:
    """The tunnel's four edge rails in /world/scene (the longest lines, of equal length) → rings."""
    long = sorted((ln for ln in lines if len(ln) > 5), key=len, reverse=True)[:4]
    if len(long) < 4 or len({len(ln) for ln in long}) != 1:
        return None
    order = sorted(range(4), key=lambda i: next(j for j, ln in enumerate(lines) if ln is long[i]))
    return np.stack([long[i] for i in order], axis=1)


def box_mesh(centre, size) -> tuple[np.ndarray, np.ndarray]:
    c, h = np.asarray(centre, float), 0.5 * np.asarray(size, float)
    v = np.array([[c[0] + sx * h[0], c[1] + sy * h[1], c[2] + sz * h[2]]
                  for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    f = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
         (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return v, np.array(f)


def _stride(n: int, keep: int) -> int:
    return max(1, int(math.ceil(n / max(1, keep))))


# --- figures ---------------------------------------------------------------------------------------

COLORS = {"path": "Viridis", "reference": "#d62728", "tunnel": "#8c96a8", "map": "#7f7f7f",
          "collision": "#e00000", "refusal": "#ff7f0e", "event": "#1f3fbf", "planner": "#9467bd"}


def scene_figure(d: FlightData, outcome: Mapping, world=None, max_map_points: int = DEFAULT_MAP_POINTS,
                 max_path_points: int = DEFAULT_PATH_POINTS):
    """The 3-D view; returns (figure, notes about its sources)."""
    import plotly.graph_objects as go

    fig = go.Figure()
    notes = {}
    rings = tunnel_rings_from_world(world) if world is not None else None
    notes["tunnel_surface"] = "world geometry" if rings is not None else None
    if rings is None:
        rings = tunnel_rings_from_scene(d.scene_lines)
        notes["tunnel_surface"] = "log /world/scene outline" if rings is not None else None
    if rings is not None:
        v, f = tube_mesh(rings)
        fig.add_trace(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], name="tunnel",
                                color=COLORS["tunnel"], opacity=0.22, flatshading=True, showlegend=True,
                                hoverinfo="skip", lighting={"ambient": 0.7, "diffuse": 0.5}))
        edges = [np.vstack([rings[:, j], [[np.nan] * 3]]) for j in range(rings.shape[1])]
        e = np.vstack(edges)
        fig.add_trace(go.Scatter3d(x=e[:, 0], y=e[:, 1], z=e[:, 2], mode="lines", name="tunnel edges",
                                   line={"color": "#555c6b", "width": 2}, hoverinfo="skip"))
    boxes = [(np.asarray(b.min_m) + np.asarray(b.max_m)) / 2 for b in world.boxes] if world is not None else []
    sizes = [np.asarray(b.max_m) - np.asarray(b.min_m) for b in world.boxes] if world is not None else []
    if world is None:
        boxes, sizes = [b[0] for b in d.scene_boxes], [b[1] for b in d.scene_boxes]
    if boxes:
        vs, fs = [], []
        for c, s in zip(boxes, sizes):
            v, f = box_mesh(c, s)
            fs.append(f + 8 * len(vs))
            vs.append(v)
        v, f = np.vstack(vs), np.vstack(fs)
        fig.add_trace(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], name="obstacles",
                                color="#b5651d", opacity=0.6, showlegend=True, hoverinfo="skip"))
    n_map = len(d.map_points)
    if n_map:
        pts = d.map_points[::_stride(n_map, max_map_points)]
        fig.add_trace(go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="markers", name="map points",
                                   marker={"size": 1.6, "color": COLORS["map"], "opacity": 0.45},
                                   hoverinfo="skip"))
    notes["map_points"] = {"total": int(n_map), "shown": int(len(d.map_points[::_stride(n_map, max_map_points)]))
                           if n_map else 0}
    ref = d.p_ref[np.isfinite(d.p_ref[:, 0])]
    if len(ref):
        ref = ref[::_stride(len(ref), max_path_points)]
        fig.add_trace(go.Scatter3d(x=ref[:, 0], y=ref[:, 1], z=ref[:, 2], mode="lines", name="reference",
                                   line={"color": COLORS["reference"], "width": 3, "dash": "dash"},
                                   hovertemplate="reference<br>x %{x:.3f} m, y %{y:.3f} m, z %{z:.3f} m<extra></extra>"))
    p = np.where(np.isfinite(d.p_true[:, :1]), d.p_true, d.p_est)
    ok = np.isfinite(p[:, 0])
    if ok.any():
        idx = np.flatnonzero(ok)[::_stride(int(ok.sum()), max_path_points)]
        speed = d.telemetry.get("speed_m_s", np.zeros(len(d.t_s)))[idx]
        fig.add_trace(go.Scatter3d(
            x=p[idx, 0], y=p[idx, 1], z=p[idx, 2], mode="lines", name="flown path",
            line={"color": np.nan_to_num(speed), "colorscale": COLORS["path"], "width": 6,
                  "colorbar": {"title": {"text": "speed [m/s]"}, "x": 0.93, "len": 0.6}},
            customdata=np.stack([d.t_s[idx], speed], axis=1),
            hovertemplate="t %{customdata[0]:.2f} s, |v| %{customdata[1]:.2f} m/s<br>"
                          "x %{x:.3f} m, y %{y:.3f} m, z %{z:.3f} m<extra>flown path</extra>"))
    plan_pts = [pl for _t, pl in d.plans if len(pl)]
    if plan_pts:
        keep = plan_pts[::_stride(len(plan_pts), 40)]
        e = np.vstack([np.vstack([pl, [[np.nan] * 3]]) for pl in keep])
        fig.add_trace(go.Scatter3d(x=e[:, 0], y=e[:, 1], z=e[:, 2], mode="lines", name="planned paths",
                                   line={"color": "#2ca02c", "width": 2}, visible="legendonly", hoverinfo="skip"))
    _event_markers_3d(fig, d, outcome)
    fig.update_layout(
        scene={"aspectmode": "data", "domain": {"x": [0.13, 0.92], "y": [0.0, 1.0]}, "xaxis": {"title": {"text": "x [m]"}}, "yaxis": {"title": {"text": "y [m]"}},
               "zaxis": {"title": {"text": "z [m]"}}, "camera": {"eye": {"x": -0.9, "y": -1.5, "z": 0.8}}},
        legend={"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.75)"},
        margin={"l": 0, "r": 0, "t": 40, "b": 0}, height=620,
        title={"text": "Flight in the tunnel (path coloured by speed)"})
    return fig, notes


def _event_markers_3d(fig, d: FlightData, outcome: Mapping) -> None:
    import plotly.graph_objects as go

    def add(name, items, color, symbol, size, label=False):
        items = [it for it in items if it.get("point") is not None]
        if not items:
            return
        q = np.array([it["point"] for it in items], float)
        fig.add_trace(go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="markers+text" if label else "markers",
                                   name=name, textposition="top center",
                                   texttemplate=name if label else None, textfont={"color": color, "size": 14},
                                   marker={"color": color, "symbol": symbol, "size": size,
                                           "line": {"color": "black", "width": 1}},
                                   text=[f"t {it['t_s']:.2f} s: {it['text']}" for it in items],
                                   hovertemplate="%{text}<extra>" + name + "</extra>"))

    add("collision", outcome["collisions"], COLORS["collision"], "diamond", 11, label=True)
    add("refusal", outcome["refusals"], COLORS["refusal"], "square", 8, label=True)
    sup = [{"t_s": e.t_s, "text": f"[{e.source}] {e.text}", "point": _position_at(d, e.t_s)}
           for e in d.events if e.source != "planner" and not COLLISION_AT.search(e.text)]
    add("supervisor events", sup, COLORS["event"], "diamond", 4)
    plan = [{"t_s": e.t_s, "text": e.text, "point": _position_at(d, e.t_s)}
            for e in d.events if e.source == "planner" and not ROUTINE_PLANNER.match(e.text)]
    add("planner events", plan, COLORS["planner"], "circle-open", 5)


TIME_ROWS = (("phase", "mission phase", 0.8), ("speed", "speed [m/s]", 1.0), ("dist", "disturbance [N]", 1.0),
             ("fx", "force x [N]", 0.8), ("fy", "force y [N]", 0.8), ("fz", "force z [N]", 0.8),
             ("clear", "clearance [m]", 0.9), ("track", "tracking error [m]", 0.9),
             ("odo", "odometry error [m]", 0.9))


def time_figure(d: FlightData, outcome: Mapping):
    """Time plots stacked on one time axis (one x axis, a y axis per row: one hover cursor)."""
    import plotly.graph_objects as go

    rows = [r[0] for r in TIME_ROWS]
    weights = np.array([r[2] for r in TIME_ROWS])
    gap = 0.018
    span = (1.0 - gap * (len(rows) - 1)) * weights / weights.sum()
    domains, top = {}, 1.0
    for name, h in zip(rows, span):
        domains[name] = (max(0.0, top - h), top)
        top -= h + gap
    yax = {name: ("y" if k == 0 else f"y{k + 1}") for k, name in enumerate(rows)}
    fig = go.Figure()
    t = d.t_s
    tel = d.telemetry
    nan = np.full(len(t), np.nan)

    def line(row, y, name, color, dash=None, width=1.6, group=None):
        fig.add_trace(go.Scatter(x=t, y=np.asarray(y, float), mode="lines", name=name, xaxis="x", yaxis=yax[row],
                                 line={"color": color, "width": width, "dash": dash}, legendgroup=group or row,
                                 hovertemplate="%{y:.3f}"))

    phase_names = list(dict.fromkeys(d.phase))
    fig.add_trace(go.Scatter(x=t, y=d.phase, mode="lines", name="phase", xaxis="x", yaxis=yax["phase"],
                             line={"color": "#444", "width": 2, "shape": "hv"}, hovertemplate="%{y}"))
    line("speed", tel.get("speed_m_s", nan), "speed |v|", "#1f77b4")
    line("speed", tel.get("v_max_m_s", nan), "v_max", "#2ca02c", width=2)
    line("dist", tel.get("disturbance", nan), "d(t)", "#ff7f0e", width=1)
    line("dist", tel.get("disturbance_peak", nan), "d_p (window peak)", "#d62728", width=2)
    fh, ft = tel.get("f_hat_W", np.full((len(t), 3), np.nan)), tel.get("f_true_W", np.full((len(t), 3), np.nan))
    for k, (row, ax, col) in enumerate((("fx", "x", "#d62728"), ("fy", "y", "#2ca02c"), ("fz", "z", "#1f77b4"))):
        line(row, fh[:, k] if fh.shape[1] > k else nan, f"f̂_{ax} (estimate)", col)
        line(row, ft[:, k] if ft.shape[1] > k else nan, f"f_{ax} (true)", "black", dash="dot", width=1.2)
    line("clear", tel.get("clearance_m", nan), "clearance", "#8c564b")
    line("track", tel.get("tracking_error_m", nan), "tracking error |p − p_ref|", "#9467bd")
    line("odo", np.linalg.norm(d.p_est - d.p_true, axis=1) if len(t) else nan, "odometry error |p̂ − p|", "#17becf")
    shapes = []
    for c in outcome["collisions"]:
        shapes.append({"type": "line", "xref": "x", "yref": "paper", "x0": c["t_s"], "x1": c["t_s"], "y0": 0, "y1": 1,
                       "line": {"color": COLORS["collision"], "width": 2, "dash": "dash"}})
    marks = [("collision", outcome["collisions"], COLORS["collision"], "x", 12),
             ("refusal", outcome["refusals"], COLORS["refusal"], "square", 9)]
    clear = tel.get("clearance_m", nan)
    for name, items, color, symbol, size in marks:
        if items:
            tt = np.array([it["t_s"] for it in items])
            yy = [float(np.interp(x, t, np.nan_to_num(clear))) if len(t) else 0.0 for x in tt]
            fig.add_trace(go.Scatter(x=tt, y=yy, mode="markers", name=name, xaxis="x", yaxis=yax["clear"],
                                     marker={"color": color, "symbol": symbol, "size": size},
                                     text=[it["text"] for it in items], hovertemplate="%{text}"))
    sup = [e for e in d.events if e.source != "planner"]
    if sup:
        fig.add_trace(go.Scatter(x=[e.t_s for e in sup], y=[_phase_at(d, e.t_s) for e in sup], mode="markers",
                                 name="supervisor events", xaxis="x", yaxis=yax["phase"],
                                 marker={"color": COLORS["event"], "symbol": "diamond", "size": 7},
                                 text=[f"[{e.source}] {e.text}" for e in sup], hovertemplate="%{text}"))
    layout: dict = {
        "height": 1250, "hovermode": "x unified", "hoversubplots": "axis",
        "margin": {"l": 80, "r": 20, "t": 70, "b": 50},
        "legend": {"orientation": "h", "x": 0.0, "y": 1.0, "yanchor": "bottom", "font": {"size": 11}},
        "shapes": shapes,
        "xaxis": {"title": {"text": "time [s]"}, "anchor": yax[rows[-1]], "showspikes": True, "spikemode": "across",
                  "spikethickness": 1, "spikedash": "solid", "spikecolor": "#888",
                  # a little past the end, so that a collision at the last sample shows
                  "range": [float(t[0]), float(t[-1]) + 0.01 * float(t[-1] - t[0])] if len(t) else None},
    }
    for name, label, _w in TIME_ROWS:
        key = "yaxis" if yax[name] == "y" else "yaxis" + yax[name][1:]
        ax = {"domain": list(domains[name]), "title": {"text": label, "font": {"size": 11}}, "anchor": "x",
              "zeroline": False}
        if name == "phase":
            ax.update({"type": "category", "categoryorder": "array", "categoryarray": phase_names})
        layout[key] = ax
    fig.update_layout(**layout)
    return fig


def _phase_at(d: FlightData, t: float) -> str:
    if not d.phase:
        return ""
    i = int(np.clip(np.searchsorted(d.t_s, t), 0, len(d.phase) - 1))
    return d.phase[i]


# --- pages -----------------------------------------------------------------------------------------

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:1.2em 2em;color:#222;background:#fff}
h1{font-size:1.45em;margin:.2em 0}h1.failed{color:#b00000}h1.ok{color:#185c18}
h2{font-size:1.15em;margin-top:1.4em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:.88em;margin:.4em 0}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
.grid{display:flex;flex-wrap:wrap;gap:2em}.missing{color:#8a4b00}
pre{background:#f7f7f7;padding:.5em;max-height:20em;overflow:auto;font-size:.82em}
details{margin:.4em 0}code{background:#f3f3f3;padding:0 3px}
"""


def _cell(v) -> str:
    if v is None:
        return "<td>—</td>"
    if isinstance(v, bool):
        return f"<td>{'yes' if v else 'no'}</td>"
    if isinstance(v, int):
        return f"<td class='num'>{v}</td>"
    if isinstance(v, float):
        return "<td>—</td>" if not math.isfinite(v) else f"<td class='num'>{v:.4g}</td>"
    if isinstance(v, (dict, list)):
        return f"<td><pre>{html.escape(json.dumps(v, indent=1))}</pre></td>"
    s = str(v)
    if "\n" in s or len(s) > 200:
        return f"<td><pre>{html.escape(s)}</pre></td>"
    return f"<td>{html.escape(s)}</td>"


def kv_table(rows: Mapping, cls: str = "") -> str:
    body = "".join(f"<tr><th>{html.escape(str(k))}</th>{_cell(v)}</tr>" for k, v in rows.items())
    return f"<table class='{cls}'>{body}</table>"


def _figure_html(fig, div_id: str, first: bool) -> str:
    return fig.to_html(full_html=False, include_plotlyjs=True if first else False, div_id=div_id,
                       config={"displaylogo": False, "responsive": True})


def page(title: str, body: str, failed: bool = False) -> str:
    cls = "failed" if failed else "ok"
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<meta name='viewport' content='width=device-width, initial-scale=1'><style>{CSS}</style></head>"
            f"<body><h1 class='{cls}' id='title'>{html.escape(title)}</h1>\n{body}\n</body></html>\n")


def flight_title(d: FlightData, outcome: Mapping, label: Optional[str] = None) -> str:
    name = label or world_name(d) or d.path.stem
    return f"Flight {name}: " + ("success" if outcome["success"] else f"{outcome_word(outcome)}: {outcome['reason']}")


def flight_html(d: FlightData, world=None, given: Optional[Mapping] = None, summary: Optional[Mapping] = None,
                label: Optional[str] = None, max_map_points: int = DEFAULT_MAP_POINTS) -> tuple[str, dict]:
    """The page of one flight and a description of it (what ``--json`` prints)."""
    outcome = flight_outcome(d)
    scene, notes = scene_figure(d, outcome, world, max_map_points)
    times = time_figure(d, outcome)
    title = flight_title(d, outcome, label)
    scene.update_layout(title={"text": html.escape(title)})
    prov, missing, unknown = provenance(d, given)
    summ = log_summary(d, outcome)
    parts = []
    if not outcome["success"]:
        what = "refused the passage" if outcome.get("refused") else "failed"
        parts.append(f"<p class='missing'><b>The flight {what}:</b> {html.escape(outcome['reason'])}"
                     + (f"; {len(outcome['collisions'])} collision(s), marked × in the 3-D view and as dashed lines "
                        "in the time plots" if outcome["collisions"] else "") + ".</p>")
    parts.append("<div class='grid'><div><h2>Summary (from the log)</h2>" + kv_table(summ) + "</div>")
    if summary:
        parts.append("<div><h2>Summary (as dapcf.fly reported it)</h2>" + kv_table(summary) + "</div>")
    miss = ("<p class='missing'>Not in the log: " + ", ".join(missing) + "."
            + (" The rows marked (dapcf.fly) come from the command that flew it, not from the log." if given else "")
            + (" Unknown: " + ", ".join(unknown) + "." if given and unknown else "") + "</p>") if missing else ""
    parts.append("<div><h2>Provenance</h2>" + kv_table(prov) + miss + "</div>")
    logfacts = {"file": str(d.path), "size": f"{d.size_bytes / 1e6:.2f} MB", "tunnel surface": notes["tunnel_surface"],
                "map points shown": f"{notes['map_points']['shown']} of {notes['map_points']['total']} "
                                    f"(last of {d.map_snapshots} snapshots"
                                    + (f", t = {d.map_t_s:.1f} s)" if d.map_t_s is not None else ")")}
    if d.truncated:
        logfacts["truncated"] = d.truncated
    logfacts.update({f"messages {k}": v for k, v in d.counts.items()})
    parts.append("<div><h2>Log</h2>" + kv_table(logfacts) + "</div></div>")
    parts.append("<h2>3-D view</h2>" + _figure_html(scene, "scene3d", True))
    parts.append("<h2>Time plots</h2><p>One time axis: hovering shows every row at that instant; dragging zooms "
                 "them all. Dashed red lines: collisions.</p>" + _figure_html(times, "timeplots", False))
    routine = sum(1 for e in d.events if e.source == "planner" and ROUTINE_PLANNER.match(e.text))
    rows = "".join(f"<tr><td class='num'>{e.t_s:.2f}</td><td>{html.escape(e.source)}</td><td>{html.escape(e.level)}</td>"
                   f"<td>{html.escape(e.text)}</td></tr>" for e in d.events
                   if not (e.source == "planner" and ROUTINE_PLANNER.match(e.text)))
    parts.append(f"<h2>Events</h2><p>{len(d.events)} events ({routine} routine re-plans not listed).</p>"
                 f"<table id='events'><tr><th>t [s]</th><th>source</th><th>level</th><th>message</th></tr>{rows}</table>")
    info = {"success": outcome["success"], "refused": outcome["refused"], "reason": outcome["reason"],
            "collisions": len(outcome["collisions"]),
            "refusals": len(outcome["refusals"]), "title": title,
            "scene_traces": [tr.name for tr in scene.data], "time_traces": [tr.name for tr in times.data],
            "tunnel_surface": notes["tunnel_surface"], "map_points": notes["map_points"],
            "provenance_missing": missing, "truncated_log": d.truncated}
    return page(title, "\n".join(parts), failed=not outcome["success"]), info


def check_out_path(out: os.PathLike | str, what: str = "--out") -> Path:
    p = Path(out)
    if p.is_dir():
        raise ReportError(f"{what}: is a directory: {p}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ReportError(f"{what}: no such directory: {parent}")
    return p


def _write(out: Path, text: str, what: str) -> int:
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as e:
        raise ReportError(f"{what}: {out}: {e.strerror or e}") from None
    return out.stat().st_size


def write_flight_report(log: os.PathLike | str, out: os.PathLike | str, world=None, given: Optional[Mapping] = None,
                        summary: Optional[Mapping] = None, label: Optional[str] = None,
                        max_map_points: int = DEFAULT_MAP_POINTS) -> dict:
    """Read ``log`` and write its page to ``out``; returns the page's description."""
    out = check_out_path(out)
    d = read_flight(log)
    text, info = flight_html(d, world, given, summary, label, max_map_points)
    size = _write(out, text, "--out")
    return {"out": str(out), "bytes": size, "log": str(d.path)} | info


def check_report_path(out: os.PathLike | str) -> Path:
    """``fly --report``'s page path, checked before the flight (``dapcf.ConfigError``)."""
    from . import ConfigError

    try:
        return check_out_path(out, "--report")
    except ReportError as e:
        raise ConfigError(str(e)) from None


def fly_report(cfg, result, out: os.PathLike | str) -> dict:
    """``fly --report``: the page of the flight just flown (its world, settings and summary);
    a page that cannot be written is a ``dapcf.ConfigError``."""
    from . import ConfigError

    try:
        return _fly_report(cfg, result, out)
    except ReportError as e:
        raise ConfigError(str(e).replace("--out", "--report", 1)) from None


def _fly_report(cfg, result, out: os.PathLike | str) -> dict:
    given = {"tunnel": cfg.tunnel_file or cfg.tunnel, "vehicle": cfg.vehicle, "controller": cfg.controller,
             "solver": cfg.solver, "speed policy": cfg.speed_policy, "seed": cfg.seed,
             "params (overrides)": json.dumps(dict(cfg.params)) if cfg.params else "{}",
             "clock": "realtime" if cfg.realtime or cfg.connect else "lockstep"}
    if cfg.speed_policy == "fixed":
        given["v_fixed [m/s]"] = cfg.v_fixed_m_s
    if cfg.connect:
        given["connect"] = cfg.connect
    given = {f"{k} (dapcf.fly)": v for k, v in given.items()}
    summary = {k: v for k, v in result.summary.items() if k != "loops"}
    return write_flight_report(result.log_path, out, world=cfg.world(), given=given, summary=summary,
                               label=cfg.world_name)


# --- the batch page --------------------------------------------------------------------------------

def _md_inline(s: str) -> str:
    s = html.escape(s, quote=False)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)


def markdown_html(md: str) -> tuple[str, list[tuple[str, str]]]:
    """The batch report's markdown (headings, paragraphs, tables, bullets) as HTML: its title and
    (heading, html) sections; images are left out (the page has interactive figures)."""
    title = ""
    sections: list[list] = [["", []]]
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            level = len(ln) - len(ln.lstrip("#"))
            text = ln[level:].strip()
            if level == 1 and not title:
                title = text
                i += 1
                continue
            if level >= 2:
                sections.append([text, []])
            sections[-1][1].append(f"<h{min(level, 3)}>{_md_inline(text)}</h{min(level, 3)}>")
        elif ln.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            head, body = block[0], [r for r in block[1:] if not all(set(c) <= set("-: ") for c in r)]
            h = "".join(f"<th>{_md_inline(c)}</th>" for c in head)
            b = "".join("<tr>" + "".join(f"<td>{_md_inline(c)}</td>" for c in r) + "</tr>" for r in body)
            sections[-1][1].append(f"<table class='results'><tr>{h}</tr>{b}</table>")
            continue
        elif ln.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_md_inline(lines[i][2:])}</li>")
                i += 1
            sections[-1][1].append("<ul>" + "".join(items) + "</ul>")
            continue
        elif ln.startswith("!["):
            pass
        elif ln.strip():
            sections[-1][1].append(f"<p>{_md_inline(ln)}</p>")
        i += 1
    return title, [(h, "\n".join(parts)) for h, parts in sections]


def _arr(series: Mapping, k: str) -> np.ndarray:
    return np.asarray(series.get(k, []), dtype=float)


def _series(results: Sequence[Mapping], **match) -> Optional[Mapping]:
    for r in results:
        if "series" in r and all(r["spec"].get(k) == v for k, v in match.items()):
            return r["series"]
    return None


def batch_figures(name: str, results: Sequence[Mapping], summary: Mapping) -> list:
    """Interactive versions of the batch report's figures for one experiment."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    from .experiments.batches import CONTROLLERS, FIGURE_TUNNEL, HOVER_HEIGHTS_M, POLICIES, TUNNELS

    colors = {"mdnmpc": "#d62728", "mdnmpc-indi": "#1f77b4"}
    figs = []
    if name == "hover":
        fig = make_subplots(rows=1, cols=2, subplot_titles=("position error per flight sample", "estimated force f̂_z"))
        for c in CONTROLLERS:
            xs, ys = [], []
            for h in HOVER_HEIGHTS_M:
                s = _series(results, height_m=h, controller=c)
                if s is None:
                    continue
                t, e = _arr(s, "t_s"), _arr(s, "error_m")
                sel = (t >= s["t0_s"]) & (t <= s["t1_s"])
                ys += e[sel].tolist()
                xs += [f"{h} m"] * int(sel.sum())
            if ys:
                fig.add_trace(go.Box(x=xs, y=ys, name=c, marker_color=colors[c], boxpoints=False,
                                     legendgroup=c), row=1, col=1)
        for h in HOVER_HEIGHTS_M:
            s = _series(results, height_m=h, controller="mdnmpc-indi")
            if s is not None:
                fig.add_trace(go.Scatter(x=_arr(s, "t_s"), y=_arr(s, "f_hat_W")[:, 2], mode="lines",
                                         name=f"f̂_z at {h} m"), row=1, col=2)
                fig.add_trace(go.Scatter(x=_arr(s, "t_s"), y=_arr(s, "f_true_W")[:, 2], mode="lines",
                                         line={"dash": "dot", "color": "black", "width": 1},
                                         name=f"true f_z at {h} m"), row=1, col=2)
        fig.update_layout(boxmode="group", height=420, title={"text": "Hover beside a wall"})
        fig.update_yaxes(title_text="position error [m]", row=1, col=1)
        fig.update_yaxes(title_text="force [N]", row=1, col=2)
        fig.update_xaxes(title_text="hover height", row=1, col=1)
        fig.update_xaxes(title_text="time [s]", row=1, col=2)
        figs.append(fig)
    elif name in ("circle", "lemniscate"):
        fig = make_subplots(rows=2, cols=2, specs=[[{"rowspan": 2}, {}], [None, {}]],
                            subplot_titles=("top view", "tracking error", "estimated force (dotted: true)"))
        sa, sb = _series(results, controller="mdnmpc"), _series(results, controller="mdnmpc-indi")
        ref = sb or sa
        if ref is not None:
            pr = _arr(ref, "p_ref")
            fig.add_trace(go.Scatter(x=pr[:, 0], y=pr[:, 1], mode="lines", name="reference",
                                     line={"color": "black", "dash": "dash", "width": 1}), row=1, col=1)
        for s, c in ((sa, "mdnmpc"), (sb, "mdnmpc-indi")):
            if s is None:
                continue
            pt = _arr(s, "p_true")
            fig.add_trace(go.Scatter(x=pt[:, 0], y=pt[:, 1], mode="lines", name=c, legendgroup=c,
                                     line={"color": colors[c], "width": 1.2}), row=1, col=1)
            fig.add_trace(go.Scatter(x=_arr(s, "t_s"), y=_arr(s, "error_m"), mode="lines", name=f"{c} error",
                                     legendgroup=c, line={"color": colors[c], "width": 1}), row=1, col=2)
        if sb is not None:
            fh, ft = _arr(sb, "f_hat_W"), _arr(sb, "f_true_W")
            for k, ax, col in ((0, "x", "#d62728"), (1, "y", "#2ca02c"), (2, "z", "#1f77b4")):
                fig.add_trace(go.Scatter(x=_arr(sb, "t_s"), y=fh[:, k], mode="lines", name=f"f̂_{ax}",
                                         line={"color": col, "width": 1}), row=2, col=2)
                fig.add_trace(go.Scatter(x=_arr(sb, "t_s"), y=ft[:, k], mode="lines", name=f"true f_{ax}",
                                         line={"color": col, "width": 1, "dash": "dot"}), row=2, col=2)
        fig.update_xaxes(title_text="x [m]", row=1, col=1)
        fig.update_yaxes(title_text="y [m]", scaleanchor="x", row=1, col=1)
        fig.update_xaxes(title_text="time [s]", row=1, col=2)
        fig.update_xaxes(title_text="time [s]", row=2, col=2)
        fig.update_yaxes(title_text="position error [m]", row=1, col=2)
        fig.update_yaxes(title_text="force [N]", row=2, col=2)
        fig.update_layout(height=620, title={"text": f"{name.capitalize()} trajectory"})
        figs.append(fig)
    elif name == "tunnels":
        s = _series(results, tunnel=FIGURE_TUNNEL)
        if s is not None:
            fig = make_subplots(rows=2, cols=1, subplot_titles=(f"{FIGURE_TUNNEL} tunnel: top view",
                                                                "speed, v_max and disturbance"),
                                row_heights=[0.45, 0.55], vertical_spacing=0.16)
            from .tunnels import make_world

            rings = tunnel_rings_from_world(make_world(tunnel=FIGURE_TUNNEL))
            if rings is not None:
                for j, lab in ((0, "tunnel walls"), (1, None)):
                    wall = rings[:, j]
                    fig.add_trace(go.Scatter(x=wall[:, 0], y=wall[:, 1], mode="lines", name=lab or "tunnel walls",
                                             legendgroup="walls", showlegend=lab is not None,
                                             line={"color": "#555c6b", "width": 2}), row=1, col=1)
            p, pr = _arr(s, "p_true"), _arr(s, "p_ref")
            v = _arr(s, "v_true")
            speed = np.linalg.norm(v, axis=1) if v.size else np.zeros(len(p))
            fig.add_trace(go.Scatter(x=p[:, 0], y=p[:, 1], mode="markers", name="flown path",
                                     marker={"color": speed, "colorscale": "Viridis", "size": 4,
                                             "colorbar": {"title": {"text": "speed [m/s]"}, "len": 0.4, "y": 0.78}}),
                          row=1, col=1)
            fig.add_trace(go.Scatter(x=pr[:, 0], y=pr[:, 1], mode="lines", name="reference",
                                     line={"color": "#d62728", "dash": "dash", "width": 1}), row=1, col=1)
            t = _arr(s, "t_s")
            fig.add_trace(go.Scatter(x=t, y=speed, name="speed |v| [m/s]", line={"color": "#1f77b4"}), row=2, col=1)
            fig.add_trace(go.Scatter(x=t, y=_arr(s, "v_max_m_s"), name="v_max [m/s]", line={"color": "#2ca02c"}),
                          row=2, col=1)
            fig.add_trace(go.Scatter(x=t, y=_arr(s, "peak_intensity"), name="d_p [N]", line={"color": "#d62728"}),
                          row=2, col=1)
            fig.update_xaxes(title_text="x [m]", row=1, col=1)
            fig.update_yaxes(title_text="y [m]", scaleanchor="x", row=1, col=1)
            fig.update_xaxes(title_text="time [s]", row=2, col=1)
            fig.update_yaxes(title_text="speed [m/s], d_p [N]", row=2, col=1)
            fig.update_layout(height=700, legend={"orientation": "h", "y": -0.12},
                              title={"text": f"{FIGURE_TUNNEL} tunnel, DAPCF, seed {r0(results, FIGURE_TUNNEL)}"})
            figs.append(fig)
        fig = go.Figure()
        tab = summary["table"]
        for k, lab in (("avg_speed_m_s", "avg speed [m/s]"), ("max_speed_m_s", "max speed [m/s]"),
                       ("avg_disturbance", "avg disturbance [N]")):
            fig.add_trace(go.Bar(x=[r["tunnel"] for r in tab], y=[r[k] for r in tab], name=lab))
        fig.update_layout(barmode="group", height=380, title={"text": "Tunnels (means over successful flights)"},
                          xaxis={"title": {"text": "tunnel"}}, yaxis={"title": {"text": "value [m/s] or [N]"}})
        figs.append(fig)
    elif name == "ablation":
        t = {(r["tunnel"], r["policy"]): r for r in summary["table"]}
        fig = make_subplots(rows=1, cols=2, subplot_titles=("success over the trials", "duration (successful)"))
        for tn in TUNNELS:
            fig.add_trace(go.Bar(x=list(POLICIES), y=[100 * (t[(tn, p)]["success_rate"] or 0.0) for p in POLICIES],
                                 name=tn, legendgroup=tn), row=1, col=1)
            fig.add_trace(go.Bar(x=list(POLICIES), y=[t[(tn, p)]["duration_s"] for p in POLICIES], name=tn,
                                 legendgroup=tn, showlegend=False), row=1, col=2)
        fig.update_yaxes(title_text="success rate [%]", row=1, col=1)
        fig.update_yaxes(title_text="traverse duration [s]", row=1, col=2)
        fig.update_xaxes(title_text="policy")
        fig.update_layout(barmode="group", height=430, title={"text": "Ablation: speed policy and controller"})
        figs.append(fig)
    return figs


def r0(results: Sequence[Mapping], tunnel: str):
    return next((r["spec"]["seed"] for r in results if "series" in r and r["spec"].get("tunnel") == tunnel), "?")


def write_batch_report(out: os.PathLike | str, names: Sequence[str], results: Mapping, summaries: Mapping,
                       meta: Mapping) -> dict:
    """The batch page: the results tables (the markdown report's, same numbers) with interactive
    figures, and the per-flight rows."""
    from .experiments import batches
    from .experiments import report as md

    out = check_out_path(out, "--report")
    title, sections = markdown_html(md.markdown(summaries, meta, {}))
    figs = {n: batch_figures(n, results[n], summaries[n]) for n in names}
    first, placed, parts, k = True, set(), [], 0
    for heading, body in sections:
        parts.append(body)
        n = next((n for n in names if heading.lower().startswith(n) and n not in placed), None)
        if n is None:
            continue
        placed.add(n)
        for fig in figs[n]:
            parts.append(_figure_html(fig, f"fig-{n}-{k}", first))
            first, k = False, k + 1
        rows = batches.rows(results[n])
        cols = list(dict.fromkeys(c for r in rows for c in r))
        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        body = "".join("<tr>" + "".join(_cell(r.get(c)) for c in cols) + "</tr>" for r in rows)
        parts.append(f"<details><summary>{len(rows)} flights, one row each</summary>"
                     f"<table class='flights'><tr>{head}</tr>{body}</table></details>")
    for n in names:
        if n not in placed:
            for fig in figs[n]:
                parts.append(_figure_html(fig, f"fig-{n}-{k}", first))
                first, k = False, k + 1
    text = page(title or "DAPCF experiments", "\n".join(parts))
    size = _write(out, text, "--report")
    return {"out": str(out), "bytes": size, "experiments": list(names), "figures": k}


# --- command line ----------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise ReportError(message)


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = _Parser(prog="python -m dapcf.report", description=__doc__.split("\n\n")[0],
                 epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", metavar="LOG.mcap", help="flight log written by python -m dapcf.fly")
    ap.add_argument("--out", metavar="FILE.html", help="page to write (default: the log's name with .html)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--tunnel", metavar="NAME", help="tunnel preset the flight flew (its surface from the world "
                                                        "geometry; default: the outline in the log)")
    where.add_argument("--tunnel-file", metavar="FILE", help="tunnel YAML file the flight flew")
    ap.add_argument("--map-points", type=int, default=DEFAULT_MAP_POINTS, metavar="N",
                    help=f"map points kept on the page (default {DEFAULT_MAP_POINTS})")
    ap.add_argument("--json", action="store_true", help="print one JSON object describing the page written")
    a = ap.parse_args(argv)
    if a.map_points < 0:
        raise ReportError(f"--map-points: must be ≥ 0, got {a.map_points}")
    return a


def main(argv: Optional[list[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        a = parse_args(argv)
        check_log_file(a.log)
        out = a.out or str(Path(a.log).with_suffix(".html"))
        world = None
        if a.tunnel or a.tunnel_file:
            from . import ConfigError
            from .tunnels import make_world

            try:
                world = make_world(tunnel=a.tunnel) if a.tunnel else make_world(tunnel_file=a.tunnel_file)
            except ConfigError as e:
                raise ReportError(str(e)) from None
        info = write_flight_report(a.log, out, world=world, max_map_points=a.map_points)
    except ReportError as e:
        print(f"dapcf.report: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(info))
    else:
        print(f"dapcf.report: wrote {info['out']} ({info['bytes'] / 1e6:.1f} MB): {info['title']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
