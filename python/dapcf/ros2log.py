"""Flight logs as a ROS 2 bag (``fly --log-format ros2``): rosbag2 folder, MCAP storage, CDR.

Written with ``rosbags`` (a pure-Python rosbag2 implementation); the message types are ROS 2
Jazzy's (``rosbags.typesys.Stores.ROS2_JAZZY``), and every connection stores its message
definition, so ``ros2 bag play`` / ``ros2 bag info`` and any rosbag2 reader open the folder.
Frames: ``world`` (z up, the simulator's W) and ``body`` (x forward, y left, z up). Stamps are
flight time (simulated time in lockstep) from 0.

==========================  ====================================  ===========================================
topic                       type                                  content
==========================  ====================================  ===========================================
/tf                         tf2_msgs/msg/TFMessage                world → body at every telemetry sample (true
                                                                  pose in simulation, else the estimate)
/vehicle/pose               geometry_msgs/msg/PoseStamped         true pose (simulation only)
/vehicle/pose_estimate      geometry_msgs/msg/PoseStamped         the controllers' state estimate
/vehicle/odometry           nav_msgs/msg/Odometry                 the estimate with its velocity (twist in
                                                                  ``body``, REP 105); covariances not recorded
                                                                  (zeros)
/reference/pose             geometry_msgs/msg/PoseStamped         reference trajectory r(t) (identity attitude)
/telemetry                  dapcf_msgs/msg/Telemetry              every /telemetry field of the MCAP log
                                                                  (definition: TELEMETRY_MSG below; NaN where
                                                                  the MCAP log has null)
/planner/path               nav_msgs/msg/Path                     each planned trajectory, sampled every 50 ms
/map/points                 sensor_msgs/msg/PointCloud2           occupied OctoMap voxel centres (x, y, z float32)
/world/markers              visualization_msgs/msg/MarkerArray    the tunnel (cross-sections and rails) and boxes
/vehicle/marker             visualization_msgs/msg/MarkerArray    collision cylinder and heading arrow in
                                                                  ``body`` (frame-locked)
/rosout                     rcl_interfaces/msg/Log                supervisor, watchdog, planner and link events
/link/stats                 std_msgs/msg/String                   MAVLink link statistics as JSON (--connect)
==========================  ====================================  ===========================================

The flight's provenance (seed, merged parameters, commit, build, CPU) goes into the bag's
``metadata.yaml`` as ``custom_data`` (keys ``dapcf.provenance.<field>``). Each drain closes the open
MCAP chunk, so a killed flight keeps its data file up to the last drain; the folder then lacks
``metadata.yaml`` until ``ros2 bag reindex`` writes it.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from .flightlog import BODY_FRAME, FRAME

TELEMETRY_TYPE = "dapcf_msgs/msg/Telemetry"
# One sample of the supervisor's telemetry (100 Hz); NaN: the flight did not have the number.
# Frames: _w world, _b body. Units in the names.
TELEMETRY_MSG = """\
std_msgs/Header header
string phase
float64 speed_m_s
float64 v_max_m_s
float64 disturbance
float64 disturbance_peak
geometry_msgs/Vector3 velocity_w
geometry_msgs/Vector3 velocity_ref_w
geometry_msgs/Vector3 f_hat_w
geometry_msgs/Vector3 tau_hat_b
geometry_msgs/Vector3 f_true_w
geometry_msgs/Vector3 tau_true_b
float64[4] thrust_cmd_n
float64[4] rpm_cmd
geometry_msgs/Vector3 w_des_b
float64 collective_n
float64 mpc_solve_ms
int32 mpc_status
int32 mpc_iterations
bool fallback_controller
float64 clearance_m
float64 tracking_error_m
float64 tunnel_s_m
float64 map_distance_m
float64 odometry_error_m
float64 position_std_max_m
int32 degenerate_directions
"""

TOPICS = {"/tf": "tf2_msgs/msg/TFMessage", "/vehicle/pose": "geometry_msgs/msg/PoseStamped",
          "/vehicle/pose_estimate": "geometry_msgs/msg/PoseStamped", "/vehicle/odometry": "nav_msgs/msg/Odometry",
          "/reference/pose": "geometry_msgs/msg/PoseStamped", "/telemetry": TELEMETRY_TYPE,
          "/planner/path": "nav_msgs/msg/Path", "/map/points": "sensor_msgs/msg/PointCloud2",
          "/world/markers": "visualization_msgs/msg/MarkerArray", "/vehicle/marker": "visualization_msgs/msg/MarkerArray",
          "/rosout": "rcl_interfaces/msg/Log"}
LINK_TOPICS = {"/link/stats": "std_msgs/msg/String"}


def typestore():
    """ROS 2 Jazzy's message types plus dapcf_msgs/msg/Telemetry."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(TELEMETRY_MSG, TELEMETRY_TYPE))
    return store


def _rot(q) -> np.ndarray:
    """R(q) for a Hamilton quaternion (w, x, y, z), body → world."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class Ros2Log:
    """Writes one flight as a ROS 2 bag folder ``path`` (same interface as flightlog.FlightLog)."""

    def __init__(self, path: os.PathLike | str, phase_names: Mapping[int, str]):
        self.path = Path(path)
        self._phases = dict(phase_names)
        self.ts = typestore()
        T = self.ts.types
        self._T = T
        self._writer = Writer(self.path, version=8, storage_plugin=StoragePlugin.MCAP)
        # zstd chunks (rosbag2's "storage" compression for MCAP): the uncompressed bag is ≈ 3× larger.
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._conn = {topic: self._writer.add_connection(topic, msgtype, typestore=self.ts)
                      for topic, msgtype in TOPICS.items()}
        self._types = dict(TOPICS)
        self._plan_seq = 0
        self.closed = False

    # -- message builders -------------------------------------------------------------------
    def _stamp(self, t: float):
        sec = int(math.floor(t))
        return self._T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)

    def _header(self, t: float, frame: str = FRAME):
        return self._T["std_msgs/msg/Header"](stamp=self._stamp(t), frame_id=frame)

    def _vec(self, v):
        return self._T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _point(self, v):
        return self._T["geometry_msgs/msg/Point"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _quat(self, q):  # ours (w, x, y, z) → ROS (x, y, z, w)
        return self._T["geometry_msgs/msg/Quaternion"](x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))

    def _pose(self, p, q):
        return self._T["geometry_msgs/msg/Pose"](position=self._point(p), orientation=self._quat(q))

    def _write(self, topic: str, msg, t: float) -> None:
        self._writer.write(self._conn[topic], int(round(t * 1e9)), self.ts.serialize_cdr(msg, self._types[topic]))

    # -- what a drain returns ---------------------------------------------------------------
    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        for k, v in values.items():
            self._writer.set_custom_data(f"{name}.{k}", str(v))

    def write_telemetry(self, tel: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(tel["t_s"], dtype=float)
        n = len(t)
        if n == 0:
            return
        a = {k: np.asarray(v, dtype=float).reshape(n, -1) for k, v in tel.items() if k != "phase"}
        finite = {k: np.all(np.isfinite(a[k]), axis=1) for k in ("p_true", "p_est", "p_ref", "q_true", "q_est")}
        for i in range(n):
            self._write_sample(tel, a, finite, i, float(t[i]))

    def _write_sample(self, tel, a, finite, i: int, t: float) -> None:
        T, identity = self._T, np.array([1.0, 0.0, 0.0, 0.0])
        truth, est = finite["p_true"][i], finite["p_est"][i]
        q_true = a["q_true"][i] if finite["q_true"][i] else identity
        q_est = a["q_est"][i] if finite["q_est"][i] else identity
        if truth or est:
            p, q = (a["p_true"][i], q_true) if truth else (a["p_est"][i], q_est)
            tf = T["geometry_msgs/msg/TransformStamped"](
                header=self._header(t), child_frame_id=BODY_FRAME,
                transform=T["geometry_msgs/msg/Transform"](translation=self._vec(p), rotation=self._quat(q)))
            self._write("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[tf]), t)
        if truth:
            self._write("/vehicle/pose", T["geometry_msgs/msg/PoseStamped"](
                header=self._header(t), pose=self._pose(a["p_true"][i], q_true)), t)
        if est:
            pose = self._pose(a["p_est"][i], q_est)
            self._write("/vehicle/pose_estimate", T["geometry_msgs/msg/PoseStamped"](header=self._header(t), pose=pose), t)
            v_B = _rot(q_est).T @ a["v_est"][i]  # nav_msgs/Odometry: twist in the child frame
            w_B = a["w_true"][i] if truth else np.full(3, np.nan)
            zeros = np.zeros(36)
            self._write("/vehicle/odometry", T["nav_msgs/msg/Odometry"](
                header=self._header(t), child_frame_id=BODY_FRAME,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zeros),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=self._vec(v_B), angular=self._vec(w_B)),
                    covariance=zeros)), t)
        if finite["p_ref"][i]:
            self._write("/reference/pose", T["geometry_msgs/msg/PoseStamped"](
                header=self._header(t), pose=self._pose(a["p_ref"][i], identity)), t)
        self._write("/telemetry", self._telemetry(tel, a, i, t, truth), t)

    def _telemetry(self, tel, a, i: int, t: float, truth: bool):
        v = a["v_true"][i] if truth else a["v_est"][i]
        err = float(np.linalg.norm(a["p_true"][i] - a["p_ref"][i])) if truth else math.nan
        odo = float(np.linalg.norm(a["p_true"][i] - a["p_est"][i])) if truth else math.nan  # estimate vs truth
        std = float(a["position_std_max_m"][i, 0]) if "position_std_max_m" in a else math.nan
        degen = int(a["degenerate_directions"][i, 0]) if "degenerate_directions" in a else 0
        s = {k: float(a[k][i, 0]) for k in ("v_max_m_s", "intensity", "peak_intensity", "collective_N",
                                            "mpc_solve_ms", "clearance_m", "tunnel_s_m", "map_distance_m")}
        return self._T[TELEMETRY_TYPE](
            header=self._header(t), phase=self._phases.get(int(tel["phase"][i]), str(int(tel["phase"][i]))),
            speed_m_s=float(np.linalg.norm(v)), v_max_m_s=s["v_max_m_s"], disturbance=s["intensity"],
            disturbance_peak=s["peak_intensity"], velocity_w=self._vec(v), velocity_ref_w=self._vec(a["v_ref"][i]),
            f_hat_w=self._vec(a["f_hat_W"][i]), tau_hat_b=self._vec(a["tau_hat_B"][i]),
            f_true_w=self._vec(a["f_true_W"][i]), tau_true_b=self._vec(a["tau_true_B"][i]),
            thrust_cmd_n=np.array(a["thrust_cmd_N"][i], dtype=np.float64),
            rpm_cmd=np.array(a["rpm_cmd"][i], dtype=np.float64), w_des_b=self._vec(a["w_des_B"][i]),
            collective_n=s["collective_N"], mpc_solve_ms=s["mpc_solve_ms"],
            mpc_status=int(a["mpc_status"][i, 0]), mpc_iterations=int(a["mpc_iterations"][i, 0]),
            fallback_controller=bool(a["controller"][i, 0]), clearance_m=s["clearance_m"], tracking_error_m=err,
            tunnel_s_m=s["tunnel_s_m"], map_distance_m=s["map_distance_m"], odometry_error_m=odo,
            position_std_max_m=std, degenerate_directions=degen)

    def write_events(self, events) -> None:
        Log = self._T["rcl_interfaces/msg/Log"]
        for t, source, text in events:
            level = Log.WARN if source in ("watchdog", "runtime") or "abort" in text else Log.INFO
            self._write("/rosout", Log(stamp=self._stamp(t), level=level, name=f"dapcf.{source}", msg=text,
                                       file="", function="", line=0), t)

    def write_plans(self, plans) -> None:
        T = self._T
        for plan in plans:
            t = float(plan["t_s"])
            poses = [T["geometry_msgs/msg/PoseStamped"](header=self._header(t), pose=self._pose(p, (1.0, 0, 0, 0)))
                     for p in plan["path_W"]]
            self._write("/planner/path", T["nav_msgs/msg/Path"](header=self._header(t), poses=poses), t)

    def write_maps(self, maps) -> None:
        T = self._T
        PF = T["sensor_msgs/msg/PointField"]
        fields = [PF(name=c, offset=4 * k, datatype=PF.FLOAT32, count=1) for k, c in enumerate("xyz")]
        for t, pts in maps:
            pts = np.ascontiguousarray(np.asarray(pts, dtype="<f4").reshape(-1, 3))
            self._write("/map/points", T["sensor_msgs/msg/PointCloud2"](
                header=self._header(float(t)), height=1, width=len(pts), fields=fields, is_bigendian=False,
                point_step=12, row_step=12 * len(pts), data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
                is_dense=True), float(t))

    def write_link(self, records, events, epoch_s: float) -> None:
        if "/link/stats" not in self._conn:
            self._conn["/link/stats"] = self._writer.add_connection("/link/stats", LINK_TOPICS["/link/stats"],
                                                                    typestore=self.ts)
            self._types.update(LINK_TOPICS)
        e0 = epoch_s if math.isfinite(epoch_s) else 0.0
        for r in records:
            t = max(0.0, r["t_mono_s"] - e0)
            self._write("/link/stats", self._T["std_msgs/msg/String"](data=json.dumps(dict(r, t_s=t))), t)
        self.write_events([(max(0.0, t_mono - e0), "link", text) for t_mono, text in events])

    # -- scene ------------------------------------------------------------------------------
    def _marker(self, t, frame, ns, mid, kind, pose, scale, rgba, points=(), frame_locked=False):
        T = self._T
        zero = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)  # 0: the marker never expires
        return T["visualization_msgs/msg/Marker"](
            header=self._header(t, frame), ns=ns, id=mid, type=kind, action=0, pose=pose, scale=self._vec(scale),
            color=T["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]), lifetime=zero,
            frame_locked=frame_locked, points=[self._point(p) for p in points], colors=[],
            texture_resource="", texture=T["sensor_msgs/msg/CompressedImage"](
                header=self._header(t, frame), format="", data=np.zeros(0, dtype=np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
            mesh_use_embedded_materials=False)

    def write_scene(self, world, t: float = 0.0) -> None:
        """The tunnel's cross-section rectangles every 0.5 m and its four rails (line strips), and
        the world's boxes, the convention of flightlog.FlightLog.write_scene."""
        from .flightlog import tunnel_outline

        M = self._T["visualization_msgs/msg/Marker"]
        identity = self._pose(np.zeros(3), (1.0, 0, 0, 0))
        grey = (0.6, 0.6, 0.7, 1.0)
        markers = [self._marker(t, FRAME, "tunnel", k, M.LINE_STRIP, identity, (0.01, 0, 0), grey, points=line)
                   for k, line in enumerate(tunnel_outline(world))]
        for k, b in enumerate(world.boxes):
            lo, hi = np.asarray(b.min_m), np.asarray(b.max_m)
            markers.append(self._marker(t, FRAME, "boxes", k, M.CUBE, self._pose(0.5 * (lo + hi), (1.0, 0, 0, 0)),
                                        hi - lo, (0.8, 0.5, 0.3, 0.6)))
        self._write("/world/markers", self._T["visualization_msgs/msg/MarkerArray"](markers=markers), t)

    def write_vehicle(self, vehicle, t: float = 0.0) -> None:
        M = self._T["visualization_msgs/msg/Marker"]
        r, h = float(vehicle.collision_radius_m), float(vehicle.collision_height_m)
        identity = self._pose(np.zeros(3), (1.0, 0, 0, 0))
        markers = [self._marker(t, BODY_FRAME, "vehicle", 0, M.CYLINDER, identity, (2 * r, 2 * r, h),
                                (0.2, 0.4, 0.9, 0.5), frame_locked=True),
                   self._marker(t, BODY_FRAME, "vehicle", 1, M.ARROW, identity, (r, 0.02, 0.05),
                                (0.9, 0.2, 0.2, 1.0), frame_locked=True)]
        self._write("/vehicle/marker", self._T["visualization_msgs/msg/MarkerArray"](markers=markers), t)

    def flush(self) -> None:
        """Close the open chunk and push it to the file: a kill loses at most the last drain."""
        storage = self._writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
        if storage is not None:
            storage.bio.flush()

    def close(self) -> None:
        if not self.closed:
            self._writer.close()
            self.closed = True
