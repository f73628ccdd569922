"""python -m dapcf.vehicle — the simulator as a MAVLink vehicle on a loopback UDP port.

Speaks the protocol of :mod:`dapcf.link` as the flight controller with
``firmware/ardupilot/dapcf_rotor.lua`` would: accepts signed SET_ACTUATOR_CONTROL_TARGET rotor
commands (unsigned or wrongly signed ones are counted and ignored), acknowledges each with
NAMED_VALUE_FLOAT DPC_SEQ, and streams HIGHRES_IMU, ESC_TELEMETRY_1_TO_4, ATTITUDE_QUATERNION,
ATTITUDE, LOCAL_POSITION_NED, HEARTBEAT and TIMESYNC replies, plus LiDAR scans as datagrams.
Script semantics: no valid command for --timeout-ms (50) after the companion took over → the
failsafe: ``land`` (the FC's own level descent, LAND mode) or ``cut`` (motors to minimum); a
valid command again hands control back. Before the first command the vehicle holds its
position (GUIDED hold). Physics: the C++ simulator (aerodynamics, sensors, LiDAR, collisions)
stepped to the wall clock at 1 kHz in batches with the GIL released.

Prints one JSON object with the vehicle's own record (ground truth) when it exits.
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import socket
import sys
import time
from typing import Optional

import numpy as np

from . import link as L
from .link import mavlink

FS_LAND, FS_CUT = "land", "cut"


class HoldController:
    """The flight controller's own position/attitude loop for hold and land (stand-in for
    ArduPilot's GUIDED hold and LAND): PD on position → thrust direction, PD on attitude →
    torque, allocation M_t⁻¹. Runs on the vehicle's state (the FC's EKF)."""

    def __init__(self, vehicle):
        from ._core import Allocation

        self.m = float(vehicle.mass_kg)
        J = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        self.J = np.diag(J.ravel()[:3]) if J.ndim == 1 else J
        self.inv = np.asarray(Allocation(vehicle).inverse)
        self.tmin, self.tmax = float(vehicle.rotor_thrust_min_N), float(vehicle.rotor_thrust_max_N)

    def thrusts(self, state, p_ref, yaw_ref: float, v_z_ref: Optional[float] = None) -> np.ndarray:
        p, v = np.asarray(state.p_W), np.asarray(state.v_W)
        q, w = np.asarray(state.q_WB), np.asarray(state.w_B)
        kp, kd = np.array([4.0, 4.0, 6.0]), np.array([3.0, 3.0, 4.0])
        a = kp * (np.asarray(p_ref) - p) - kd * v
        if v_z_ref is not None:
            a[2] = 3.0 * (v_z_ref - v[2])
        a = np.clip(a, -3.0, 3.0)
        f = self.m * (a + np.array([0.0, 0.0, 9.81]))
        R = L._rotation(q)
        z_d = f / np.linalg.norm(f)
        x_c = np.array([math.cos(yaw_ref), math.sin(yaw_ref), 0.0])
        y_d = np.cross(z_d, x_c)
        y_d /= np.linalg.norm(y_d)
        R_d = np.column_stack([np.cross(y_d, z_d), y_d, z_d])
        E = 0.5 * (R_d.T @ R - R.T @ R_d)
        e_R = np.array([E[2, 1], E[0, 2], E[1, 0]])
        tau = self.J @ (-60.0 * e_R - 12.0 * w) + np.cross(w, self.J @ w)
        collective = float(f @ R[:, 2])
        return np.clip(self.inv @ np.concatenate([[collective], tau]), self.tmin, self.tmax)


def initial_state(world, mission_params=None):
    """Hover at the tunnel mission's take-off point, facing the tunnel (as the FlightSystem)."""
    from ._core import FlightParams, FlightSystem, VehicleState

    fp = FlightParams()
    if mission_params is not None:
        fp.mission = mission_params
    fs = FlightSystem(world, fp)
    t = np.asarray(world.centerline_tangent(0.0), dtype=float)
    yaw = math.atan2(t[1], t[0])
    s = VehicleState.hover(np.asarray(fs.takeoff_W), 0.0)
    s.q_WB = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return s, yaw


class MavlinkVehicle:
    def __init__(self, listen: str, key: Optional[bytes], tunnel: str = "straight", tunnel_file=None, seed: int = 0,
                 vehicle_file=None, timeout_ms: float = 50.0, failsafe: str = FS_LAND, imu_rate_hz: float = 500.0,
                 odometry_rate_hz: float = 100.0, ack_every: int = 1, allow_unsigned_ids=()):
        from ._core import SimulatedVehicleParams, SimulatedVehicle
        from .tunnels import make_world
        from .vehicles import DEFAULT_VEHICLE, load_vehicle

        host, port = L.parse_address(listen)
        self.key = key
        self.world = make_world(tunnel_file=tunnel_file) if tunnel_file else make_world(tunnel=tunnel)
        self.vp = load_vehicle(vehicle_file or DEFAULT_VEHICLE)
        self.initial, self.yaw = initial_state(self.world)
        self.hover_N = float(self.vp.hover_thrust_per_rotor_N())
        self.initial.thrust_N = np.full(4, self.hover_N)
        self.sim = SimulatedVehicle(self.world, self.vp, SimulatedVehicleParams(), self.initial)
        self.sim.reset(seed)
        self.ctrl = HoldController(self.vp)
        self.ep = L.Endpoint((host, port), key, L.VEHICLE_SYSID, L.VEHICLE_COMPID,
                             allow_unsigned_ids=tuple(allow_unsigned_ids))
        self.lidar_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.timeout_s = timeout_ms * 1e-3
        self.failsafe_action = failsafe
        self.imu_every = max(1, int(round(1000.0 / imu_rate_hz)))
        self.odom_period_s = 1.0 / odometry_rate_hz
        self.ack_every = ack_every
        self.peers: dict[tuple, float] = {}
        self.companion: Optional[tuple] = None
        self.lidar_port: Optional[int] = None
        self.mode = "hold"           # hold | companion | failsafe_land | failsafe_cut | landed
        self.hold_p = np.asarray(self.initial.p_W, dtype=float)
        self.cmd_thrust = np.full(4, self.hover_N)
        self.last_cmd_s: Optional[float] = None
        self.last_seq: Optional[int] = None
        self.events: list[tuple[float, str]] = []
        self.commands_accepted = 0
        self.commands_rejected = 0
        self.odometry_in = 0
        self.collided = False
        self.min_clearance = math.inf
        self.max_motor_change_by_rejected = 0.0
        self._imu_k = 0
        self._scan_seq = 0
        self._t0 = time.monotonic()
        self._next_hb = 0.0
        self._next_att = 0.0
        self._stop = False

    # -- clock: the vehicle's boot time ----------------------------------------------------
    def boot_s(self) -> float:
        return time.monotonic() - self._t0

    def event(self, text: str) -> None:
        self.events.append((round(self.boot_s(), 4), text))

    # -- receive ---------------------------------------------------------------------------
    def _receive(self, timeout_s: Optional[float]) -> bool:
        """One datagram (blocking up to timeout_s; None: non-blocking). Every sender becomes a
        telemetry peer, as ArduPilot's UDP link answers whoever talks to it; only accepted
        (signed) messages act."""
        sock = self.ep.sock
        if timeout_s is None:
            sock.setblocking(False)
        else:
            sock.settimeout(timeout_s)
        try:
            data, addr = sock.recvfrom(65536)
        except (socket.timeout, BlockingIOError, OSError):
            return False
        now = self.boot_s()
        if addr not in self.peers and len(self.peers) < 8:
            self.peers[addr] = now
            self.heartbeat()
        elif addr in self.peers:
            self.peers[addr] = now
        for m in self.ep.decode_datagram(data):
            self.handle(m, addr)
        return True

    def handle(self, m, addr) -> None:
        now = self.boot_s()
        if self.companion is None and m.get_type() == "HEARTBEAT":
            self.companion = addr
        t = m.get_type()
        if t == "SET_ACTUATOR_CONTROL_TARGET":
            c = L.decode_rotor_command(m)
            if c is None:
                self.commands_rejected += 1
                return
            if self.last_seq is not None and not 0 < (c.seq - self.last_seq) % L.SEQ_MOD < L.SEQ_MOD // 2:
                self.commands_rejected += 1  # older than the newest
                return
            self.last_seq = c.seq
            self.commands_accepted += 1
            self.companion = addr
            self.last_cmd_s = now
            self.cmd_thrust = c.thrust_frac * float(self.vp.rotor_thrust_max_N)
            if c.motors_off:
                self.cmd_thrust = np.full(4, float(self.vp.rotor_thrust_min_N))
            if self.mode in ("hold", "failsafe_land", "failsafe_cut"):
                if self.mode != "hold":
                    self.event(f"commands back: control to the companion (was {self.mode})")
                else:
                    self.event("companion took control")
                self.mode = "companion"
            if self.commands_accepted % self.ack_every == 0:
                self.ep.send(self.ep.mav.named_value_float_encode(int(now * 1e3) & 0xFFFFFFFF, L.ACK_NAME.encode(),
                                                                  float(c.seq)), addr)
        elif t == "TIMESYNC":
            if m.tc1 == 0:
                self.ep.send(self.ep.mav.timesync_encode(int(now * 1e9), m.ts1), addr)
        elif t == "NAMED_VALUE_INT" and m.name == "DPC_LIDAR":
            if self.companion is None or addr == self.companion:
                self.lidar_port = int(m.value)
                self.companion = addr
        elif t == "ODOMETRY":
            self.odometry_in += 1

    # -- send ------------------------------------------------------------------------------
    def broadcast(self, msg, companion_only: bool = False) -> None:
        if companion_only:
            if self.companion:
                self.ep.send(msg, self.companion)
            return
        now = self.boot_s()
        for addr, seen in list(self.peers.items()):
            if now - seen > 5.0 and addr != self.companion:
                del self.peers[addr]
                continue
            self.ep.send(msg, addr)

    def send_batch(self, b) -> None:
        mav = self.ep.mav
        for row in b["imu"]:
            self._imu_k += 1
            if self._imu_k % self.imu_every:
                continue
            f, w = L.flu_to_frd(row[1:4]), L.flu_to_frd(row[4:7])
            self.broadcast(mav.highres_imu_encode(int(row[0] * 1e6), *map(float, f), *map(float, w), 0, 0, 0, 0, 0, 0,
                                                  0, 0b111111), companion_only=True)
        for row in b["rotor_speed"]:
            rpm = [int(min(65535, max(0, round(x)))) for x in row[1:5]]
            self.broadcast(mav.esc_telemetry_1_to_4_encode([0] * 4, [0] * 4, [0] * 4, [0] * 4, rpm, [0] * 4),
                           companion_only=True)
        for row in b["odometry"]:
            t_ms = int(round(row[0] * 1e3)) & 0xFFFFFFFF
            p, q, v, w = row[1:4], row[4:8], row[8:11], row[11:14]
            qn = L.quat_flu_enu_to_frd_ned(q)
            wf = L.flu_to_frd(w)
            self.broadcast(mav.attitude_quaternion_encode(t_ms, *map(float, qn), *map(float, wf), [0.0] * 4))
            pn, vn = L.enu_to_ned(p), L.enu_to_ned(v)
            self.broadcast(mav.local_position_ned_encode(t_ms, *map(float, pn), *map(float, vn)))
            if row[0] >= self._next_att:  # ATTITUDE for ground stations at 10 Hz
                self._next_att = row[0] + 0.1
                r, pch, y = L.euler_zyx(qn)
                self.broadcast(mav.attitude_encode(t_ms, r, pch, y, *map(float, wf)))
        if self.lidar_port and self.companion:
            for t_s, pts in b["scans"]:
                self._scan_seq += 1
                data = L.pack_scan(self.key, self._scan_seq, float(t_s), np.asarray(pts).T)
                try:
                    self.lidar_sock.sendto(data, (self.companion[0], self.lidar_port))
                except OSError:
                    pass

    def heartbeat(self) -> None:
        mode = {"hold": L.COPTER_MODE_GUIDED, "companion": L.COPTER_MODE_GUIDED_NOGPS,
                "failsafe_land": L.COPTER_MODE_LAND, "failsafe_cut": L.COPTER_MODE_LAND,
                "landed": L.COPTER_MODE_LAND}[self.mode]
        armed = self.mode not in ("landed", "failsafe_cut")
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        self.broadcast(self.ep.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                    base, mode, mavlink.MAV_STATE_ACTIVE))

    # -- the loop --------------------------------------------------------------------------
    def rotor_thrusts(self) -> np.ndarray:
        now = self.boot_s()
        if self.mode == "companion" and now - self.last_cmd_s > self.timeout_s:
            self.mode = "failsafe_land" if self.failsafe_action == FS_LAND else "failsafe_cut"
            self.event(f"command timeout ({(now - self.last_cmd_s) * 1e3:.0f} ms > {self.timeout_s * 1e3:.0f} ms): "
                       f"{self.failsafe_action}")
            self.hold_p = np.asarray(self.sim.state.p_W, dtype=float)
        st = self.sim.state
        if self.mode == "companion":
            return self.cmd_thrust
        if self.mode == "hold":
            return self.ctrl.thrusts(st, self.hold_p, self.yaw)
        if self.mode == "failsafe_land":
            ground = float(self.initial.p_W[2]) - 0.3
            if st.p_W[2] < ground + 0.12 and abs(st.v_W[2]) < 0.1:
                self.mode = "landed"
                self.event("landed (failsafe)")
            return self.ctrl.thrusts(st, self.hold_p, self.yaw, v_z_ref=-0.5)
        return np.full(4, float(self.vp.rotor_thrust_min_N))

    def run(self, duration_s: float = math.inf) -> dict:
        sys.setswitchinterval(0.0005)
        self._t0 = time.monotonic()
        wall0 = time.monotonic()
        steps = 0
        late = 0.0
        while not self._stop:
            now = self.boot_s()
            if now >= duration_s:
                break
            while self._receive(None):
                pass
            self.sim.set_rotor_command(self.rotor_thrusts())
            b = self.sim.run_until(now, 50)
            steps += b["steps"]
            late = max(late, now - self.sim.time)
            if b["collided"] and not self.collided:
                self.collided = True
                self.event(f"collision at {np.round(b['contact_point_W'], 3).tolist()}")
            if math.isfinite(b["clearance_m"]):
                self.min_clearance = min(self.min_clearance, float(b["clearance_m"]))
            self.send_batch(b)
            if now >= self._next_hb:
                self._next_hb = now + 1.0
                self.heartbeat()
            # Sleep until the next tick or the next datagram.
            self._receive(max(1e-4, self.sim.time + self.sim.dt - self.boot_s()))
        wall = time.monotonic() - wall0
        st = self.sim.state
        s = self.ep.stats
        return {"duration_s": wall, "physics_steps": steps, "realtime_factor": self.sim.time / wall if wall else None,
                "max_lag_s": late, "collided": self.collided,
                "min_clearance_m": self.min_clearance if math.isfinite(self.min_clearance) else None,
                "final_position_W": [float(x) for x in st.p_W], "mode": self.mode,
                "commands_accepted": self.commands_accepted, "commands_rejected": self.commands_rejected,
                "rejected_signature": s.rejected_signature, "rejected_unsigned": s.rejected_unsigned,
                "malformed": s.malformed, "truncated": s.truncated, "unknown": s.unknown,
                "odometry_in": self.odometry_in, "events": self.events}

    def stop(self, *_a) -> None:
        self._stop = True


def main(argv: Optional[list[str]] = None) -> int:
    from .tunnels import tunnel_names

    ap = argparse.ArgumentParser(prog="python -m dapcf.vehicle", description=__doc__.split("\n\n")[0])
    ap.add_argument("--listen", default="udp:127.0.0.1:14560", help="udp:127.0.0.1:PORT (loopback only)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--tunnel", choices=tunnel_names(), default="straight")
    where.add_argument("--tunnel-file", metavar="FILE")
    ap.add_argument("--vehicle", metavar="FILE", help="vehicle YAML file or preset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--key", metavar="FILE", help="MAVLink signing key file (default $DAPCF_MAVLINK_KEY or "
                                                   "~/.config/dapcf/mavlink.key)")
    ap.add_argument("--insecure", action="store_true", help="no MAVLink signing (accept unsigned commands)")
    ap.add_argument("--timeout-ms", type=float, default=50.0, help="command silence before the failsafe")
    ap.add_argument("--failsafe", choices=(FS_LAND, FS_CUT), default=FS_LAND)
    ap.add_argument("--imu-rate", type=float, default=500.0, help="HIGHRES_IMU rate [Hz] (≤ 1000)")
    ap.add_argument("--duration", type=float, default=math.inf, help="exit after this many seconds")
    ap.add_argument("--json", action="store_true", help="print the vehicle record as one JSON object at exit")
    args = ap.parse_args(argv)
    try:
        key = L.resolve_key(args.key, args.insecure)
        if not 1.0 <= args.timeout_ms <= 10000.0:
            raise ValueError("--timeout-ms must be in [1, 10000]")
        if not 1.0 <= args.imu_rate <= 1000.0:
            raise ValueError("--imu-rate must be in [1, 1000]")
        v = MavlinkVehicle(args.listen, key, tunnel=args.tunnel, tunnel_file=args.tunnel_file, seed=args.seed,
                           vehicle_file=args.vehicle, timeout_ms=args.timeout_ms, failsafe=args.failsafe,
                           imu_rate_hz=args.imu_rate)
    except (ValueError, FileNotFoundError, OSError) as e:
        print(f"dapcf.vehicle: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, v.stop)
    signal.signal(signal.SIGINT, v.stop)
    print(f"dapcf.vehicle: listening on {v.ep.address[0]}:{v.ep.address[1]} "
          f"({'signed' if key else 'UNSIGNED'}), tunnel {args.tunnel_file or args.tunnel}", file=sys.stderr, flush=True)
    rec = v.run(args.duration)
    if args.json:
        print(json.dumps(rec))
    return 0


if __name__ == "__main__":
    sys.exit(main())
