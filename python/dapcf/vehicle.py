"""python -m dapcf.vehicle — the simulator as a MAVLink vehicle on a loopback UDP port.

Speaks the protocol of :mod:`dapcf.link` as the flight controller with
``firmware/ardupilot/dapcf_rotor.lua`` would: accepts signed SET_ACTUATOR_CONTROL_TARGET rotor
commands (unsigned or wrongly signed ones are counted and ignored), acknowledges each with
NAMED_VALUE_FLOAT DPC_SEQ, and streams HIGHRES_IMU, ESC_TELEMETRY_1_TO_4, ATTITUDE_QUATERNION,
ATTITUDE, LOCAL_POSITION_NED, HEARTBEAT and TIMESYNC replies, plus LiDAR scans as datagrams.
Sessions: each start is a new boot with its own session number (``--state FILE`` keeps the
counter, as the script keeps DPC_BOOT), announced as NAMED_VALUE_FLOAT DPC_BOOT; commands bound
to another boot are refused, a new companion session takes over. Script semantics: no valid command for --timeout-ms (50) after the companion took over → the
failsafe: ``land`` (the FC's own level descent, LAND mode) or ``cut`` (motors to minimum); a
valid command again hands control back. Before the first command the vehicle holds its
position (GUIDED hold). Physics: the C++ simulator (aerodynamics, sensors, LiDAR, collisions)
stepped at 1 kHz to absolute deadlines on a C++ thread (``dapcf._core.MavlinkSimVehicle``);
this module only sets it up and reports.

LiDAR: the simulated sensor's frames go to the port the companion announces (NAMED_VALUE_INT
DPC_LIDAR), as our HMAC-tagged datagrams (``--lidar-format datagram``, the default) or, with
``--lidar-format livox-sdk2`` and the Mid-360 model (``--lidar-model mid360``), as the Livox SDK2
point packets a real Mid-360 sends (the companion's ``dapcf.fly --lidar-input livox-sdk2``):
96 equally spaced points per packet, no-return beams as (0, 0, 0), the sensor's own clock.

``--firmware stock`` is stock ArduPilot instead (the companion's ``--link-mode attitude``): no
script, so rotor commands are ignored (counted); signed SET_ATTITUDE_TARGET body rates + thrust
drive the FC's own rate loop (an ArduPilot-style PID per axis at 1 kHz, then the mixer); the
same command timeout and failsafe. With the default ``--firmware lua`` SET_ATTITUDE_TARGET is
ignored (counted).

Parameters and signing set-up as ArduPilot serves them (PARAM_REQUEST_LIST / _READ / PARAM_SET,
SETUP_SIGNING; mavlink_sim_vehicle.hpp): the table of ``--params FILE`` (ArduPilot's .parm format,
default ``configs/ardupilot/sim_vehicle.parm``, a correctly set-up vehicle) with DPC_TIMEOUT_MS,
DPC_FS_ACT, DPC_ACK and DPC_BOOT replaced by what this vehicle does. ``--insecure`` starts it
without a key, as a new flight controller; SETUP_SIGNING then installs one. ``--usb`` makes the
link ArduPilot's USB port (channel 0): unsigned frames accepted whatever the key, no rotor
commands.

Subcommands for a real flight controller (or this one), :mod:`dapcf.vehicle_setup`:
``python -m dapcf.vehicle check --connect URL [--json]`` checks its parameters against
``configs/ardupilot/requirements.yaml``; ``python -m dapcf.vehicle provision-key --connect URL
--key FILE --trusted`` gives it the signing key.

Prints one JSON object with the vehicle's own record (ground truth) when it exits.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import threading
from typing import Optional

import numpy as np

from . import link as L

FS_LAND, FS_CUT = "land", "cut"
FIRMWARES = ("lua", "stock")
LIDAR_FORMATS = ("datagram", "livox-sdk2")
LIDAR_MODELS = ("spinning16", "mid360")
LIVOX_NO_RETURN = ("zero", "max-range")
SCENE_START_HEIGHT_M = 1.0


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
    """Set-up and record around the C++ MavlinkSimVehicle (its physics and receive threads)."""

    def __init__(self, listen: str, key: Optional[bytes], tunnel: str = "straight", tunnel_file=None, scene=None, seed: int = 0,
                 vehicle_file=None, timeout_ms: float = 50.0, failsafe: str = FS_LAND, imu_rate_hz: float = 500.0,
                 ack_every: int = 1, allow_unsigned_ids=(), firmware: str = "lua", state_file=None,
                 params_file=None, param_list_skip_every: int = 0, usb: bool = False,
                 lidar_format: str = "datagram", lidar_model: Optional[str] = None,
                 lidar_decimation: Optional[int] = None, livox_data_type: int = 1, sim_params=None,
                 livox_no_return: str = "zero"):
        from ._core import LidarModel, MavlinkSimVehicle, MavlinkSimVehicleParams, SimFirmware, SimLidarFormat, \
            SimulatedVehicle, SimulatedVehicleParams, VehicleFailsafe
        from .tunnels import make_world
        from .vehicle_setup import read_parm, sim_params_file
        from .vehicles import DEFAULT_VEHICLE, load_vehicle

        host, port = L.parse_address(listen)
        if failsafe not in (FS_LAND, FS_CUT):
            raise ValueError(f"failsafe must be {FS_LAND} or {FS_CUT}, got {failsafe!r}")
        if firmware not in FIRMWARES:
            raise ValueError(f"firmware must be lua or stock, got {firmware!r}")
        if lidar_format not in LIDAR_FORMATS:
            raise ValueError(f"lidar_format must be one of {', '.join(LIDAR_FORMATS)}, got {lidar_format!r}")
        sim_params = dict(sim_params or {})  # SimulatedVehicleParams fields, as a mission's params.sim
        file_lidar = sim_params.get("lidar") if isinstance(sim_params.get("lidar"), dict) else {}
        lidar_model = lidar_model or file_lidar.get("model") or ("mid360" if lidar_format == "livox-sdk2" else "spinning16")
        if lidar_model not in LIDAR_MODELS:
            raise ValueError(f"lidar_model must be one of {', '.join(LIDAR_MODELS)}, got {lidar_model!r}")
        self.firmware = firmware
        self.key = key
        if scene is not None:  # a scene without a tunnel: start SCENE_START_HEIGHT_M above its floor at x = y = 0
            from ._core import VehicleState
            from .tunnels import load_scene

            spec = load_scene(scene)
            self.world = make_world(scene=scene)
            floor = float(spec.floor_z_m) if spec.has_floor else 0.0
            self.initial, self.yaw = VehicleState.hover(np.array([0.0, 0.0, floor + SCENE_START_HEIGHT_M]), 0.0), 0.0
        else:
            self.world = make_world(tunnel_file=tunnel_file) if tunnel_file else make_world(tunnel=tunnel)
            self.initial, self.yaw = initial_state(self.world)
        self.vp = load_vehicle(vehicle_file or DEFAULT_VEHICLE)
        self.initial.thrust_N = np.full(4, float(self.vp.hover_thrust_per_rotor_N()))
        from . import config

        sp = config.build(SimulatedVehicleParams, sim_params, path="sim")
        lp = sp.lidar
        lp.model = getattr(LidarModel, lidar_model)
        if lidar_decimation is not None:
            m = lp.mid360
            m.decimation = int(lidar_decimation)
            lp.mid360 = m
        sp.lidar = lp
        self.sim = SimulatedVehicle(self.world, self.vp, sp, self.initial)
        p = MavlinkSimVehicleParams()
        p.host, p.port = host, port
        p.command_timeout_s = timeout_ms * 1e-3
        p.failsafe = getattr(VehicleFailsafe, failsafe)
        p.imu_rate_hz = imu_rate_hz
        p.ack_every = ack_every
        p.allow_unsigned_ids = list(allow_unsigned_ids)
        p.firmware = getattr(SimFirmware, firmware)
        p.state_file = str(state_file) if state_file else ""
        p.param_list_skip_every = param_list_skip_every
        p.usb_channel = usb
        p.lidar_format = getattr(SimLidarFormat, lidar_format.replace("-", "_"))
        p.livox_data_type = int(livox_data_type)
        if livox_no_return not in LIVOX_NO_RETURN:
            raise ValueError(f"livox_no_return must be one of {', '.join(LIVOX_NO_RETURN)}, got {livox_no_return!r}")
        p.livox_no_return_points = livox_no_return == "max-range"
        p.hold_p_W = np.asarray(self.initial.p_W, dtype=float)
        p.hold_yaw_rad = self.yaw
        p.ground_z_m = floor if scene is not None else float(self.initial.p_W[2]) - 0.3
        table = read_parm(params_file or sim_params_file())
        self.core = MavlinkSimVehicle(p, self.vp, key, self.sim, seed)
        # The script's parameters say what this vehicle does (where the table has them at all).
        own = {"DPC_TIMEOUT_MS": timeout_ms, "DPC_FS_ACT": 0 if failsafe == FS_LAND else 1, "DPC_ACK": ack_every,
               "DPC_BOOT": self.core.session}
        self.core.set_parameters([(n, float(own.get(n, v))) for n, v in table])
        self.address = (host, self.core.local_port)
        self._stop = threading.Event()

    # -- what tests and ground truth read (thread-safe copies from C++) ------------------------
    @property
    def mode(self) -> str:
        return self.core.mode

    @property
    def cmd_thrust(self) -> np.ndarray:
        return np.asarray(self.core.command_thrust)

    @property
    def attitude_target(self) -> np.ndarray:
        """Last accepted SET_ATTITUDE_TARGET (stock): [thrust 0..1, body rates FLU]; NaN before."""
        return np.asarray(self.core.attitude_target)

    @property
    def state(self):
        return self.core.state

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.core.events

    @property
    def counters(self) -> dict:
        return self.core.record

    @property
    def session(self) -> int:
        """This boot's session (DPC_BOOT): commands must carry it."""
        return self.core.session

    @property
    def commands_accepted(self) -> int:
        return self.core.record["commands_accepted"]

    def boot_s(self) -> float:
        return self.core.boot_s()

    def set_transmit_enabled(self, on: bool) -> None:
        self.core.set_transmit_enabled(on)

    @property
    def parameters(self) -> dict[str, tuple[float, int]]:
        """The parameter table served now: name → (value, MAV_PARAM_TYPE)."""
        return {n: (v, t) for n, v, t in self.core.parameters}

    # -- the run ---------------------------------------------------------------------------
    def run(self, duration_s: float = math.inf, fault: Optional[dict] = None) -> dict:
        """Runs until duration_s (vehicle boot time) or stop(); returns the vehicle's record.

        ``fault`` (the fault campaign's link faults), timed from the companion's take-over:
        ``{"kind": "stall", "after_s": S, "ms": D}`` stops this whole process (SIGSTOP) for D ms,
        a helper process resumes it (SIGCONT): the vehicle's link and script side stall, and the
        physics thread flies the missed ticks on the flight controller's core as it was (its
        command timeout and failsafe timed by the ticks, as a real core keeps its loop);
        ``{"kind": "loss", "after_s": S}``: the vehicle stops transmitting for good."""
        self.core.start(min(duration_s, 1e9))
        take_over = None
        self.fault_events: list = []
        try:
            while not self._stop.is_set() and not self.core.wait(0.01 if fault else 0.1):
                if not fault:
                    continue  # short waits: signal handlers run between them
                if take_over is None and self.core.record["commands_accepted"] > 0:
                    take_over = self.core.boot_s()
                if take_over is None or self.core.boot_s() < take_over + float(fault["after_s"]):
                    continue
                at = self.core.boot_s()
                if fault["kind"] == "stall":
                    import os
                    import subprocess

                    ms = float(fault["ms"])
                    self.fault_events.append((round(at, 4), f"fault: process stalled {ms:g} ms"))
                    subprocess.Popen(["/bin/sh", "-c", f"kill -STOP {os.getpid()}; sleep {ms / 1e3:.3f}; "
                                      f"kill -CONT {os.getpid()}"])
                else:
                    self.fault_events.append((round(at, 4), "fault: link lost (transmitter off)"))
                    self.core.set_transmit_enabled(False)
                self.fault_events.append((round(take_over, 4), "fault: companion took over (reference)"))
                fault = None
        finally:
            self.core.stop()
        r = self.core.record
        st = self.core.state
        return {"duration_s": r["duration_s"], "physics_steps": r["physics_steps"],
                "realtime_factor": r["sim_time_s"] / r["duration_s"] if r["duration_s"] else None,
                "max_lag_s": r["max_lag_s"], "overruns": r["overruns"],
                "fc_stalls": r["fc_stalls"], "fc_held_ticks": r["fc_held_ticks"], "max_step_s": r["max_step_s"],
                "max_wake_late_s": r["max_wake_late_s"], "collided": r["collided"],
                "touched_down": r["touched_down"], "touchdown_speed_m_s": r["touchdown_speed_m_s"],
                "min_clearance_m": r["min_clearance_m"],
                "final_position_W": [float(x) for x in st.p_W], "mode": r["mode"],
                "firmware": r["firmware"], "commands_accepted": r["commands_accepted"],
                "commands_rejected": r["commands_rejected"], "commands_ignored": r["commands_ignored"],
                "session": r["session"], "companion_session": r["companion_session"],
                "rejected_session": r["rejected_session"],
                "rejected_signature": r["rejected_signature"], "rejected_unsigned": r["rejected_unsigned"],
                "malformed": r["malformed"], "truncated": r["truncated"], "unknown": r["unknown"],
                "odometry_in": r["odometry_in"], "scans_sent": r["scans_sent"],
                "lidar_packets_sent": r["lidar_packets_sent"], "realtime": r["realtime"],
                "signing": r["signing"], "setup_signing": r["setup_signing"], "param_sets": r["param_sets"],
                "events": [(round(t, 4), text) for t, text in self.core.events],
                "fault_events": list(getattr(self, "fault_events", []))}

    def stop(self, *_a) -> None:
        self._stop.set()


def main(argv: Optional[list[str]] = None) -> int:
    from .limits import ArgumentParser, one_line
    from .tunnels import tunnel_names

    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("check", "provision-key"):
        from . import vehicle_setup

        return (vehicle_setup.main_check if argv[0] == "check" else vehicle_setup.main_provision)(argv[1:])
    ap = ArgumentParser(prog="python -m dapcf.vehicle", description=__doc__.split("\n\n")[0],
                        epilog="subcommands: check --connect URL [--json] | provision-key --connect URL "
                               "--key FILE --trusted (python -m dapcf.vehicle check --help)")
    ap.add_argument("--listen", default="udp:127.0.0.1:14560", help="udp:127.0.0.1:PORT (loopback only)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--tunnel", choices=tunnel_names(), default="straight")
    where.add_argument("--tunnel-file", metavar="FILE")
    where.add_argument("--scene", metavar="SCENE", help="scene preset or file instead of a tunnel (e.g. open); "
                       f"the vehicle starts {SCENE_START_HEIGHT_M:g} m above its floor at x = y = 0")
    ap.add_argument("--vehicle", metavar="FILE", help="vehicle YAML file or preset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--key", metavar="FILE", help="MAVLink signing key file (default $DAPCF_MAVLINK_KEY or "
                                                   "~/.config/dapcf/mavlink.key)")
    ap.add_argument("--insecure", action="store_true", help="no MAVLink signing (accept unsigned commands)")
    ap.add_argument("--state", metavar="FILE", help="boot counter file (the script's DPC_BOOT): each start adds one "
                    "and uses it as its session, so commands recorded in an earlier run are refused; "
                    "without it a random session per start")
    ap.add_argument("--timeout-ms", type=float, default=50.0, help="command silence before the failsafe")
    ap.add_argument("--failsafe", choices=(FS_LAND, FS_CUT), default=FS_LAND)
    ap.add_argument("--firmware", choices=FIRMWARES, default="lua",
                    help="lua: ArduPilot + dapcf_rotor.lua (rotor commands); stock: stock ArduPilot "
                         "(SET_ATTITUDE_TARGET body rates + thrust, its own rate loop)")
    ap.add_argument("--imu-rate", type=float, default=500.0, help="HIGHRES_IMU rate [Hz] (≤ 1000)")
    ap.add_argument("--usb", action="store_true", help="serve as ArduPilot's USB port (channel 0): unsigned frames "
                    "accepted whatever the key (SETUP_SIGNING too), rotor commands refused as the script does")
    ap.add_argument("--params", metavar="FILE", help="the parameter table it serves, ArduPilot's .parm format "
                    "(default configs/ardupilot/sim_vehicle.parm: a correctly set-up vehicle)")
    ap.add_argument("--lidar-format", choices=LIDAR_FORMATS, default="datagram",
                    help="datagram: our HMAC-tagged scans; livox-sdk2: an emulated Livox Mid-360's SDK2 point packets "
                         "(for dapcf.fly --lidar-input livox-sdk2)")
    ap.add_argument("--lidar-model", choices=LIDAR_MODELS, help="simulated LiDAR (default spinning16; mid360 with "
                    "--lidar-format livox-sdk2, which needs it)")
    ap.add_argument("--lidar-decimation", type=int, metavar="K",
                    help="Mid-360: keep every K-th fired point (default 1: the real 200 000 points/s)")
    ap.add_argument("--livox-no-return", choices=LIVOX_NO_RETURN, default="zero",
                    help="livox-sdk2: beams without a return as (0, 0, 0), as a real Mid-360 sends them, or as points "
                         "at max range in their direction (which a real sensor cannot report; the map then carves "
                         "free space along them, as with the datagram scans)")
    ap.add_argument("--sim-params", metavar="FILE", help="YAML of the simulated vehicle's fields, as a mission's "
                    "params.sim (e.g. lidar: {model: mid360, mount_rpy_deg: [0, 20, 0]}); the options above override it")
    ap.add_argument("--livox-data-type", type=int, choices=(1, 2), default=1,
                    help="livox-sdk2 point format: 1 Cartesian 32 bit (mm), 2 Cartesian 16 bit (cm)")
    ap.add_argument("--duration", type=float, default=math.inf, help="exit after this many seconds")
    ap.add_argument("--json", action="store_true", help="print the vehicle record as one JSON object at exit")
    ap.add_argument("--fault-stall-ms", type=float, metavar="MS", help="fault campaign: stop this process "
                    "(SIGSTOP/SIGCONT) for MS milliseconds, --fault-after-s after the companion took over")
    ap.add_argument("--fault-link-loss", action="store_true", help="fault campaign: stop transmitting for good, "
                    "--fault-after-s after the companion took over")
    ap.add_argument("--fault-after-s", type=float, default=0.0, metavar="S", help="when the link fault starts, "
                    "seconds after the companion took over (default 0)")
    args = ap.parse_args(argv)
    try:
        from .vehicle_setup import read_parm

        try:
            key = L.resolve_key(args.key, args.insecure)
        except ValueError as e:
            raise ValueError(f"--key: {e}") from None
        if args.params:
            try:
                read_parm(args.params)
            except ValueError as e:
                raise ValueError(f"--params: {e}") from None
        if not 1.0 <= args.timeout_ms <= 10000.0:
            raise ValueError("--timeout-ms must be in [1, 10000]")
        if not 1.0 <= args.imu_rate <= 1000.0:
            raise ValueError("--imu-rate must be in [1, 1000]")
        if args.lidar_decimation is not None and not 1 <= args.lidar_decimation <= 100000:
            raise ValueError("--lidar-decimation must be in [1, 100000]")
        sim_params = None
        if args.sim_params:
            from . import config

            sim_params = config.load_yaml(args.sim_params)
        fault = None
        if args.fault_stall_ms is not None and args.fault_link_loss:
            raise ValueError("--fault-stall-ms and --fault-link-loss exclude each other")
        if not (math.isfinite(args.fault_after_s) and 0.0 <= args.fault_after_s <= 3600.0):
            raise ValueError("--fault-after-s must be in [0, 3600]")
        if args.fault_stall_ms is not None:
            if not (math.isfinite(args.fault_stall_ms) and 1.0 <= args.fault_stall_ms <= 60000.0):
                raise ValueError("--fault-stall-ms must be in [1, 60000]")
            fault = {"kind": "stall", "after_s": args.fault_after_s, "ms": args.fault_stall_ms}
        elif args.fault_link_loss:
            fault = {"kind": "loss", "after_s": args.fault_after_s}
        v = MavlinkVehicle(args.listen, key, tunnel=args.tunnel, tunnel_file=args.tunnel_file, scene=args.scene,
                           seed=args.seed,
                           vehicle_file=args.vehicle, timeout_ms=args.timeout_ms, failsafe=args.failsafe,
                           imu_rate_hz=args.imu_rate, firmware=args.firmware, state_file=args.state,
                           params_file=args.params, usb=args.usb,
                           lidar_format=args.lidar_format, lidar_model=args.lidar_model,
                           lidar_decimation=args.lidar_decimation, livox_data_type=args.livox_data_type,
                           sim_params=sim_params, livox_no_return=args.livox_no_return)
    except (ValueError, FileNotFoundError, OSError) as e:  # ConfigError is a ValueError
        print(one_line(f"dapcf.vehicle: {e}"), file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, v.stop)
    signal.signal(signal.SIGINT, v.stop)
    print(f"dapcf.vehicle: listening on {v.address[0]}:{v.address[1]} "
          f"({'signed' if key else 'UNSIGNED'}), {args.firmware} firmware, "
          f"{'scene ' + args.scene if args.scene else 'tunnel ' + (args.tunnel_file or args.tunnel)}"
          f"{', LiDAR as Livox SDK2 packets' if args.lidar_format == 'livox-sdk2' else ''}",
          file=sys.stderr, flush=True)
    rec = v.run(args.duration, fault)
    if args.json:
        print(json.dumps(rec))
    return 0


if __name__ == "__main__":
    sys.exit(main())
