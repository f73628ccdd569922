"""Flight logs as MCAP with Foxglove's standard schemas, written while the flight runs.

Topics (``world`` frame, z up; timestamps are simulated or vehicle time):

=========================  ==========================  =============================================
topic                      schema                      content
=========================  ==========================  =============================================
/vehicle/pose              foxglove.PoseInFrame        true pose (simulation) or the estimate
/vehicle/pose_estimate     foxglove.PoseInFrame        the controllers' state estimate
/reference/pose            foxglove.PoseInFrame        reference trajectory r(t)
/telemetry                 JSON (dapcf.Telemetry)      velocity, v_max, disturbance d(t) and peak,
                                                       estimated and true force/torque, rotor
                                                       commands, MDNMPC solver statistics, phase
/planner/path              foxglove.SceneUpdate        each planned trajectory and its via points
/map/points                foxglove.PointCloud         occupied OctoMap voxels (every second)
/world/scene               foxglove.SceneUpdate        the tunnel or room (walls, boxes)
/tf                        foxglove.FrameTransform     world → body at every telemetry sample (the true
                                                       pose in simulation, else the estimate)
/vehicle/body              foxglove.SceneUpdate        the collision cylinder and a heading arrow in
                                                       the ``body`` frame (frame-locked: it moves with
                                                       /tf, so Foxglove's 3-D panel shows the vehicle)
/supervisor/events         foxglove.Log                mission transitions, watchdogs, planner events
/link/stats                JSON (dapcf.LinkStats)      MAVLink link (--connect): rates, loss, round
                                                       trip, rejected packets; link events in
                                                       /supervisor/events (name "link")
=========================  ==========================  =============================================

Each drain (every 0.25 s of wall time by default, fly.run_flight) writes every topic and then
flushes, which closes the open chunk: a killed flight (``kill -9``) loses at most what was
recorded since the last drain began (the period plus one drain's own time, under 0.5 s), on
every topic. ``read_log`` and ``read_topics`` read such a cut log up to the damage, and ``python -m dapcf.flightlog recover LOG.mcap`` rewrites it as a complete MCAP file
(indexes and summary), so that any MCAP reader opens it.

Numbers the flight did not have (no ground truth on a real vehicle, no MPC solve in a step) are
JSON ``null``; the telemetry schema says so (``"type": ["number", "null"]``).
"""
from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

import foxglove
from foxglove.channels import (FrameTransformChannel, LogChannel, PointCloudChannel, PoseInFrameChannel,
                               SceneUpdateChannel)
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import (
    Color,
    ArrowPrimitive,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PointCloud,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

FRAME = "world"
BODY_FRAME = "body"
TOPICS = ("/vehicle/pose", "/vehicle/pose_estimate", "/reference/pose", "/telemetry", "/planner/path",
          "/map/points", "/world/scene", "/supervisor/events", "/tf", "/vehicle/body")
LINK_TOPICS = ("/link/stats",)  # flights over MAVLink (--connect) only

_NUM = {"type": ["number", "null"]}  # null: the flight did not have this number (NaN)
_VEC = {"type": "array", "items": _NUM}
TELEMETRY_SCHEMA = {
    "title": "dapcf.Telemetry",
    "type": "object",
    "properties": {
        "phase": {"type": "string"},
        "speed_m_s": _NUM, "v_max_m_s": _NUM,
        "disturbance": _NUM, "disturbance_peak": _NUM,
        "velocity_W": _VEC, "velocity_ref_W": _VEC,
        "f_hat_W": _VEC, "tau_hat_B": _VEC, "f_true_W": _VEC, "tau_true_B": _VEC,
        "thrust_cmd_N": _VEC, "rpm_cmd": _VEC, "w_des_B": _VEC, "collective_N": _NUM,
        "mpc_solve_ms": _NUM, "mpc_status": {"type": "integer"},
        "mpc_iterations": {"type": "integer"}, "fallback_controller": {"type": "boolean"},
        "clearance_m": _NUM, "tracking_error_m": _NUM,
    },
}


def _ts(t: float) -> Timestamp:
    sec = int(math.floor(t))
    return Timestamp(sec, int(round((t - sec) * 1e9)) % 1_000_000_000)


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _pose(p, q) -> Pose:
    """A pose from a position and a finite unit quaternion (w, x, y, z)."""
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3])))


class FlightLog:
    """Writes one flight to ``path``; call the ``write_*`` methods with what the flight drained."""

    def __init__(self, path: os.PathLike | str, phase_names: Mapping[int, str]):
        self.path = Path(path)
        self._phases = dict(phase_names)
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(str(self.path), allow_overwrite=True, context=self._ctx,
                                          writer_options=MCAPWriteOptions(chunk_size=64 * 1024))
        c = self._ctx
        self._pose = PoseInFrameChannel("/vehicle/pose", context=c)
        self._pose_est = PoseInFrameChannel("/vehicle/pose_estimate", context=c)
        self._ref = PoseInFrameChannel("/reference/pose", context=c)
        self._telemetry = foxglove.Channel(
            "/telemetry", context=c, message_encoding="json",
            schema=foxglove.Schema(name="dapcf.Telemetry", encoding="jsonschema",
                                   data=json.dumps(TELEMETRY_SCHEMA).encode()))
        self._path = SceneUpdateChannel("/planner/path", context=c)
        self._map = PointCloudChannel("/map/points", context=c)
        self._scene = SceneUpdateChannel("/world/scene", context=c)
        self._events = LogChannel("/supervisor/events", context=c)
        self._tf = FrameTransformChannel("/tf", context=c)
        self._body = SceneUpdateChannel("/vehicle/body", context=c)
        self._link = None
        self._plan_id = 0
        self.closed = False

    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        """An MCAP metadata record (string values): the flight's provenance."""
        self._writer.write_metadata(name, {str(k): str(v) for k, v in values.items()})

    # -- what a drain returns ---------------------------------------------------------------
    def write_telemetry(self, tel: Mapping[str, np.ndarray]) -> None:
        # Columns are converted once per drain (NaN → None, JSON's null), not per sample: the
        # log shares the flight's cores, and per-sample numpy indexing cost ≈ 6 % of its speed.
        t = np.asarray(tel["t_s"], dtype=float)
        n = len(t)
        if n == 0:
            return

        def rows(a) -> list:
            a = np.asarray(a, dtype=float).reshape(n, -1)
            o = a.astype(object)
            o[~np.isfinite(a)] = None
            return o.tolist()

        def col(a) -> list:
            return [r[0] for r in rows(a)]

        def finite(a) -> np.ndarray:
            return np.all(np.isfinite(np.asarray(a, dtype=float).reshape(n, -1)), axis=1)

        truth, est_ok, ref_ok = finite(tel["p_true"]), finite(tel["p_est"]), finite(tel["p_ref"])
        q_true_ok, q_est_ok = finite(tel["q_true"]), finite(tel["q_est"])
        v = np.where(truth[:, None], tel["v_true"], tel["v_est"])
        err = np.where(truth, np.linalg.norm(np.asarray(tel["p_true"]) - np.asarray(tel["p_ref"]), axis=1), np.nan)
        fields = {
            "speed_m_s": col(np.linalg.norm(v, axis=1)), "v_max_m_s": col(tel["v_max_m_s"]),
            "disturbance": col(tel["intensity"]), "disturbance_peak": col(tel["peak_intensity"]),
            "velocity_W": rows(v), "velocity_ref_W": rows(tel["v_ref"]),
            "f_hat_W": rows(tel["f_hat_W"]), "tau_hat_B": rows(tel["tau_hat_B"]),
            "f_true_W": rows(tel["f_true_W"]), "tau_true_B": rows(tel["tau_true_B"]),
            "thrust_cmd_N": rows(tel["thrust_cmd_N"]), "rpm_cmd": rows(tel["rpm_cmd"]),
            "w_des_B": rows(tel["w_des_B"]), "collective_N": col(tel["collective_N"]),
            "mpc_solve_ms": col(tel["mpc_solve_ms"]),
        }
        phases = [self._phases.get(int(ph), str(int(ph))) for ph in tel["phase"]]
        status = [int(x) for x in tel["mpc_status"]]
        iterations = [int(x) for x in tel["mpc_iterations"]]
        fallback = [bool(x) for x in tel["controller"]]
        clearance, tracking = col(tel["clearance_m"]), col(err)
        p_true, p_est, p_ref = (np.asarray(tel[k], dtype=float).tolist() for k in ("p_true", "p_est", "p_ref"))
        q_true, q_est = np.asarray(tel["q_true"], dtype=float).tolist(), np.asarray(tel["q_est"], dtype=float).tolist()
        identity = [1.0, 0.0, 0.0, 0.0]
        for i in range(n):
            ts, ns = _ts(float(t[i])), _ns(float(t[i]))
            if truth[i]:
                self._pose.log(PoseInFrame(timestamp=ts, frame_id=FRAME,
                                           pose=_pose(p_true[i], q_true[i] if q_true_ok[i] else identity)),
                               log_time=ns)
            if est_ok[i]:
                self._pose_est.log(PoseInFrame(timestamp=ts, frame_id=FRAME,
                                               pose=_pose(p_est[i], q_est[i] if q_est_ok[i] else identity)),
                                   log_time=ns)
            if truth[i] or est_ok[i]:  # world → body: the truth where there is one, else the estimate
                p, q, q_ok = (p_true[i], q_true[i], q_true_ok[i]) if truth[i] else (p_est[i], q_est[i], q_est_ok[i])
                q = q if q_ok else identity
                self._tf.log(FrameTransform(timestamp=ts, parent_frame_id=FRAME, child_frame_id=BODY_FRAME,
                                            translation=Vector3(x=p[0], y=p[1], z=p[2]),
                                            rotation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3])), log_time=ns)
            if ref_ok[i]:
                self._ref.log(PoseInFrame(timestamp=ts, frame_id=FRAME, pose=_pose(p_ref[i], identity)), log_time=ns)
            msg = {"phase": phases[i]}
            for k, values in fields.items():
                msg[k] = values[i]
            msg.update({"mpc_status": status[i], "mpc_iterations": iterations[i], "fallback_controller": fallback[i],
                        "clearance_m": clearance[i], "tracking_error_m": tracking[i]})
            self._telemetry.log(json.dumps(msg).encode(), log_time=ns)

    def write_vehicle(self, vehicle, t: float = 0.0) -> None:
        """The vehicle's collision cylinder (VehicleParams.collision_radius_m / _height_m) and an
        arrow along body x, frame-locked to ``body`` so that they follow /tf."""
        r, h = float(vehicle.collision_radius_m), float(vehicle.collision_height_m)
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        body = CylinderPrimitive(pose=_pose(np.zeros(3), identity), size=Vector3(x=2 * r, y=2 * r, z=h),
                                 bottom_scale=1.0, top_scale=1.0, color=Color(r=0.2, g=0.4, b=0.9, a=0.5))
        heading = ArrowPrimitive(pose=_pose(np.zeros(3), identity), shaft_length=0.8 * r, shaft_diameter=0.02,
                                 head_length=0.2 * r, head_diameter=0.05, color=Color(r=0.9, g=0.2, b=0.2, a=1.0))
        entity = SceneEntity(timestamp=_ts(t), frame_id=BODY_FRAME, id="vehicle", frame_locked=True,
                             cylinders=[body], arrows=[heading])
        self._body.log(SceneUpdate(entities=[entity]), log_time=_ns(t))

    def write_events(self, events) -> None:
        for t, source, text in events:
            level = LogLevel.Warning if source in ("watchdog", "runtime") or "abort" in text else LogLevel.Info
            self._events.log(Log(timestamp=_ts(t), level=level, message=text, name=source), log_time=_ns(t))

    def write_plans(self, plans) -> None:
        for plan in plans:
            self._plan_id += 1
            pts = [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in plan["path_W"]]
            vias = [SpherePrimitive(pose=_pose(p, np.array([1.0, 0, 0, 0])), size=Vector3(x=0.04, y=0.04, z=0.04),
                                    color=Color(r=1.0, g=0.6, b=0.0, a=1.0)) for p in plan["via_points_W"]]
            entity = SceneEntity(timestamp=_ts(plan["t_s"]), frame_id=FRAME, id="plan",
                                 lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.02,
                                                                   points=pts, color=Color(r=0.1, g=0.8, b=0.2, a=1.0))],
                                 spheres=vias)
            self._path.log(SceneUpdate(entities=[entity]), log_time=_ns(plan["t_s"]))

    def write_maps(self, maps) -> None:
        for t, pts in maps:
            pts = np.asarray(pts, dtype=np.float32).reshape(-1, 3)
            fields = [PackedElementField(name=n, offset=4 * k, type=PackedElementFieldNumericType.Float32)
                      for k, n in enumerate("xyz")]
            self._map.log(PointCloud(timestamp=_ts(t), frame_id=FRAME, pose=_pose(np.zeros(3), np.array([1.0, 0, 0, 0])),
                                     point_stride=12, fields=fields, data=pts.tobytes()), log_time=_ns(t))

    def write_link(self, records, events, epoch_s: float) -> None:
        """Link statistics and events from dapcf.link (host monotonic stamps; epoch_s: flight time 0)."""
        if self._link is None:
            self._link = foxglove.Channel("/link/stats", context=self._ctx, message_encoding="json",
                                          schema=foxglove.Schema(name="dapcf.LinkStats", encoding="jsonschema",
                                                                 data=json.dumps({"type": "object"}).encode()))
        e0 = epoch_s if math.isfinite(epoch_s) else 0.0
        for r in records:
            t = max(0.0, r["t_mono_s"] - e0)
            self._link.log(json.dumps(dict(r, t_s=t)).encode(), log_time=_ns(t))
        for t_mono, text in events:
            t = max(0.0, t_mono - e0)
            level = LogLevel.Warning if "lost" in text else LogLevel.Info
            self._events.log(Log(timestamp=_ts(t), level=level, message=text, name="link"), log_time=_ns(t))

    def write_scene(self, world, t: float = 0.0) -> None:
        """The world as line outlines (tunnel cross-sections and rails) plus its boxes."""
        grey = Color(r=0.6, g=0.6, b=0.7, a=1.0)
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.01, color=grey,
                               points=[Point3(x=float(q[0]), y=float(q[1]), z=float(q[2])) for q in line])
                 for line in tunnel_outline(world)]
        cubes = []
        for b in world.boxes:
            lo, hi = np.asarray(b.min_m), np.asarray(b.max_m)
            c = 0.5 * (lo + hi)
            cubes.append(CubePrimitive(pose=_pose(c, np.array([1.0, 0, 0, 0])),
                                       size=Vector3(x=float(hi[0] - lo[0]), y=float(hi[1] - lo[1]), z=float(hi[2] - lo[2])),
                                       color=Color(r=0.8, g=0.5, b=0.3, a=0.6)))
        entity = SceneEntity(timestamp=_ts(t), frame_id=FRAME, id="world", lines=lines, cubes=cubes)
        self._scene.log(SceneUpdate(entities=[entity]), log_time=_ns(t))

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        if not self.closed:
            self._writer.close()
            self.closed = True


def tunnel_outline(world) -> list[list[np.ndarray]]:
    """A tunnel as line strips: its cross-section rectangle every 0.5 m (and at both ends) and the
    four rails along its corners; no lines for a world without a tunnel."""
    if not world.has_tunnel:
        return []
    L = world.tunnel_length
    rails: list[list[np.ndarray]] = [[] for _ in range(4)]
    rings = []
    for s in np.linspace(0.0, L, max(2, int(L / 0.1) + 1)):
        c = np.asarray(world.centerline_point(s))
        tan = np.asarray(world.centerline_tangent(s))
        w, h = world.cross_section_size(s)
        left = np.cross([0.0, 0.0, 1.0], tan)
        left /= np.linalg.norm(left)
        up = np.cross(tan, left)
        corners = [c + 0.5 * w * left - 0.5 * h * up, c - 0.5 * w * left - 0.5 * h * up,
                   c - 0.5 * w * left + 0.5 * h * up, c + 0.5 * w * left + 0.5 * h * up]
        for k, q in enumerate(corners):
            rails[k].append(q)
        if abs(s % 0.5) < 0.05 or s in (0.0, L):
            rings.append(corners + [corners[0]])
    return rings + rails


class LogContents:
    """What a (possibly cut) log holds, in file order: schemas, channels, messages, metadata."""

    def __init__(self):
        self.header = None
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.messages: list = []      # mcap.records.Message, file order
        self.metadata: list = []      # mcap.records.Metadata
        self.complete = False         # the footer was reached
        self.damage: Optional[str] = None  # why reading stopped early

    def topic(self, message) -> str:
        return self.channels[message.channel_id].topic


def read_log(path: os.PathLike | str) -> LogContents:
    """Every record of ``path`` up to its end or its first damaged record (a flight killed while
    writing leaves a chunk half written and no summary): a cut log reads as what it holds."""
    from mcap import records as R
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    out = LogContents()
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, R.Header):
                    out.header = rec
                elif isinstance(rec, R.Schema):
                    out.schemas[rec.id] = rec
                elif isinstance(rec, R.Channel):
                    out.channels[rec.id] = rec
                elif isinstance(rec, R.Message):
                    if rec.channel_id in out.channels:
                        out.messages.append(rec)
                elif isinstance(rec, R.Metadata):
                    out.metadata.append(rec)
                elif isinstance(rec, R.Footer):
                    out.complete = True
        except (McapError, ValueError, EOFError, OSError, struct.error, UnicodeDecodeError) as e:
            out.damage = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    return out


def read_topics(path: os.PathLike | str) -> dict[str, int]:
    """Message count per topic (tests, README); a cut log gives the counts of what it holds."""
    counts: dict[str, int] = {}
    log = read_log(path)
    for m in log.messages:
        t = log.topic(m)
        counts[t] = counts.get(t, 0) + 1
    return counts


def recover(path: os.PathLike | str, out: os.PathLike | str | None = None) -> dict:
    """Rewrite a cut log as a complete MCAP file (chunks, indexes, summary): everything up to the
    damage, messages in time order. ``out`` defaults to ``path`` itself (replaced atomically)."""
    from mcap.writer import CompressionType, Writer

    src = Path(path)
    dst = Path(out) if out is not None else src
    log = read_log(src)
    if log.header is None:
        raise ValueError(f"{src}: not an MCAP file (no header record)")
    tmp = dst.with_name(dst.name + ".recovering")
    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=256 * 1024)
        w.start(profile=log.header.profile, library=log.header.library)
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in log.schemas.items()}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                               dict(c.metadata))
                       for cid, c in log.channels.items()}
        for m in sorted(log.messages, key=lambda m: m.log_time):
            w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        for md in log.metadata:
            w.add_metadata(md.name, dict(md.metadata))
        w.finish()
    os.replace(tmp, dst)
    counts: dict[str, int] = {}
    for m in log.messages:
        counts[log.topic(m)] = counts.get(log.topic(m), 0) + 1
    return {"path": str(dst), "was_complete": log.complete, "damage": log.damage, "messages": len(log.messages),
            "topics": counts}


def main(argv: Optional[list[str]] = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m dapcf.flightlog",
                                 description="Flight logs: list a log's topics, or recover one cut short.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    tp = sub.add_parser("topics", help="message count per topic (a cut log: what it holds)")
    tp.add_argument("log", metavar="LOG.mcap")
    rp = sub.add_parser("recover", help="rewrite a log cut short (kill -9, crash) as a complete MCAP file")
    rp.add_argument("log", metavar="LOG.mcap")
    rp.add_argument("--out", metavar="FILE.mcap", help="write here instead of replacing LOG.mcap")
    args = ap.parse_args(argv)
    if not Path(args.log).is_file():
        print(f"dapcf.flightlog: {args.log}: no such file", file=sys.stderr)
        return 2
    try:
        if args.cmd == "topics":
            print(json.dumps(read_topics(args.log), indent=1))
        else:
            print(json.dumps(recover(args.log, args.out)))
    except (ValueError, OSError) as e:
        print(f"dapcf.flightlog: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
