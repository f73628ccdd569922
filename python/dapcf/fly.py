"""python -m dapcf.fly — one flight.

With no arguments: the simulated sloped tunnel with the full DAPCF (adaptive speed, MDNMPC +
dual-loop INDI, RTI back end), in lockstep simulated time. A mission file (YAML) can hold every
option; command-line options override it. Writes an MCAP log (Foxglove) under runs/ unless
--log says otherwise, optionally a figure (--plot), and prints a summary (--json: one object).
Exit status: 0 success, 1 the flight failed (the reason on stderr), 2 bad input.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import gc
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Mapping, Optional

import pydantic

from . import config, limits, realisations
from ._core import (ClockMode, ConfigError, ControllerKind, FlightParams, FlightSystem, MissionKind,
                    MissionPhase, SpeedPolicy)
from .tunnels import make_world, tunnel_names
from .vehicles import DEFAULT_VEHICLE, load_vehicle

SUMMARY_KEYS = ("success", "collided", "reached_goal", "duration_s", "avg_speed_m_s", "max_speed_m_s",
                "avg_disturbance", "v_max_min_m_s", "v_max_mean_m_s", "min_clearance_m", "tracking_rmse_m",
                "lateral_error_rms_m", "lateral_error_max_m",
                "vertical_error_rms_m", "vertical_error_max_m", "time_to_exit_s", "odometry_error_rms_m", "odometry_error_max_m",
                "degenerate_time_fraction", "deadline_misses", "realtime_factor")
# DAPCF and the ablation's baselines (docs/baselines.md, "Baselines"). The baselines fly the same
# references on the same state estimate, without INDI or the disturbance estimate. A baseline's
# tuned gains live in configs/controllers/<name>.yaml (with the command that produced them),
# merged under the flight's own params.
CONTROLLERS = {"mdnmpc-indi": ControllerKind.mdnmpc_indi, "mdnmpc": ControllerKind.mdnmpc,
               "mdnmpc-integral": ControllerKind.mdnmpc_integral, "se3-tuned": ControllerKind.se3,
               "se3-integral": ControllerKind.se3_integral, "pid-cascade": ControllerKind.pid_cascade}
SOLVERS = ("rti", "ipopt")
LINK_MODES = ("rotor", "attitude")
LIDAR_INPUTS = ("datagram", "livox-sdk2")  # dapcf.link.LIDAR_INPUTS (not imported: it needs pymavlink)
LOG_FORMATS = ("mcap", "ros2")
POLICIES = {"adaptive": SpeedPolicy.adaptive, "fixed": SpeedPolicy.fixed}
PHASES = {int(v): k for k, v in MissionPhase.__members__.items()}
# --perception: the FlightParams layer each setting implies (the mission's params win).
# ideal: the 16-line instantaneous scan, truth-plus-noise odometry and the observer prediction;
# realistic: the sweeping Livox Mid-360, the LIO odometry model (docs/perception.md) and the
# error-state Kalman filter on the IMU and the delayed odometry; the map decides each voxel by
# the vote of every beam (a Mid-360 frame's density with its range noise closes a 0.6 m tunnel
# under OctoMap's "any return marks occupied"). The Mid-360 is pitched 15° nose-down: upright,
# its −7° lower edge never reaches a tunnel's floor within the map's 2 m carving range, so the
# section's lowest 0.1 m and the goal's surroundings stay unknown. The filter fuses the LIO's
# velocity along a degenerate axis (0.05 m/s 1σ, the LIO's own dead reckoning after ~5 s at
# its 0.01 m/s² bias residual) instead of its own flight-controller IMU integration alone
# (docs/perception.md has the measurements). LIO odometry comes once per
# 10 Hz frame, 25-75 ms after it: its watchdog allows one missed frame (0.1 + 0.1 + 0.075 s, to 0.3).
DEFAULT_PERCEPTION = "ideal"
PERCEPTION = {"ideal": {"estimator": "observer_prediction"},
              "realistic": {"estimator": "eskf",
                            "sim": {"lidar": {"model": "mid360", "mount_rpy_deg": [0.0, 15.0, 0.0]}, "odometry_source": "lio"},
                            "map": {"beam_vote": True}, "eskf": {"degenerate_velocity_std_m_s": 0.05},
                            "mission": {"odometry_timeout_s": 0.3}}}


Text = Annotated[str, pydantic.StringConstraints(max_length=limits.MAX_PATH_CHARS)]


class MissionFile(pydantic.BaseModel):
    """Top level of a mission file; ``params`` holds any FlightParams field (nested)."""
    model_config = pydantic.ConfigDict(extra="forbid")
    tunnel: Optional[Text] = None
    tunnel_file: Optional[Text] = None
    vehicle: Optional[Text] = None
    controller: Optional[Text] = None
    solver: Optional[Text] = None
    speed_policy: Optional[Text] = None
    v_fixed_m_s: Optional[pydantic.StrictFloat | pydantic.StrictInt] = None
    perception: Optional[Text] = None
    seed: Optional[pydantic.StrictInt] = None
    realisation: Optional[Text] = None
    realtime: Optional[pydantic.StrictBool] = None
    log: Optional[Text] = None
    log_format: Optional[Text] = None
    plot: Optional[Text] = None
    params: Optional[dict[str, Any]] = None


def check_options(cfg: "FlightConfig", names: Optional[Mapping[str, str]] = None) -> None:
    """The top-level options of a flight (from a mission file or the command line), checked
    before anything is built; ``names`` maps an option to how the error names it (``--seed``)."""
    names = names or {}
    label = lambda k: names.get(k, k)  # noqa: E731
    for key, allowed in (("controller", CONTROLLERS), ("solver", SOLVERS), ("speed_policy", POLICIES),
                         ("perception", PERCEPTION), ("link_mode", LINK_MODES), ("lidar_input", LIDAR_INPUTS)):
        v = getattr(cfg, key)
        if v not in allowed:
            raise ConfigError(f"{label(key)}: must be one of {', '.join(allowed)}, got {limits.shown(v)}")
    if isinstance(cfg.seed, bool) or not isinstance(cfg.seed, int):
        raise ConfigError(f"{label('seed')}: must be an integer, got {limits.shown(cfg.seed)}")
    config.check_value(FlightParams, "seed", cfg.seed, label("seed"))
    if cfg.v_fixed_m_s is not None:
        config.check_value(FlightParams, "fixed_speed_m_s", cfg.v_fixed_m_s, label("v_fixed_m_s"))
    realisations.profile_fields(cfg.realisation)  # an unknown profile name is refused here
    for key in ("tunnel_file", "vehicle", "log", "plot", "key"):
        if getattr(cfg, key) is not None:
            limits.check_path(getattr(cfg, key), label(key))


@dataclass
class FlightConfig:
    """One flight, resolved from the mission file and the command line."""
    tunnel: Optional[str] = "sloped"
    tunnel_file: Optional[str] = None
    vehicle: str = DEFAULT_VEHICLE
    controller: str = "mdnmpc-indi"
    solver: str = "rti"
    speed_policy: str = "adaptive"
    v_fixed_m_s: Optional[float] = None  # None: FlightParams.fixed_speed_m_s
    perception: str = DEFAULT_PERCEPTION
    seed: int = 0
    realisation: str = realisations.DEFAULT_REALISATION  # plant profile (configs/realisations.yaml)
    realtime: bool = False
    log: Optional[str] = None
    log_format: str = "mcap"          # mcap (Foxglove schemas, dapcf.flightlog) or ros2 (a bag, dapcf.ros2log)
    plot: Optional[str] = None
    params: Mapping[str, Any] = field(default_factory=dict)
    connect: Optional[str] = None     # MAVLink vehicle (udp:127.0.0.1:PORT) instead of the built-in sim
    key: Optional[str] = None         # MAVLink signing key file
    insecure: bool = False            # no MAVLink signing
    link_mode: str = "rotor"          # --connect: rotor (Lua script) or attitude (stock firmware)
    lidar_input: str = "datagram"     # --connect: our HMAC scan datagrams or a Livox Mid-360's SDK2 packets
    lidar_listen: Optional[str] = None  # --connect: HOST:PORT of the LiDAR socket (a Mid-360: 192.168.1.50:56301)
    lidar_source: Optional[str] = None  # --connect: accept LiDAR packets from this address only

    def flight_params(self) -> FlightParams:
        if self.controller not in CONTROLLERS:
            raise ConfigError(f"controller: must be one of {', '.join(CONTROLLERS)}, got {self.controller!r}")
        # Layers, later wins: the realisation profile (the plant's spreads), the controller's tuned
        # gains, then the mission's own params.
        if self.perception not in PERCEPTION:
            raise ConfigError(f"perception: must be one of {', '.join(PERCEPTION)}, got {self.perception!r}")
        profile = {"sim": {"simulator": {"realisation": realisations.profile_fields(self.realisation)}}}
        profile = merge_params(profile, PERCEPTION[self.perception])
        layered = merge_params(merge_params(profile, controller_gains(self.controller)), self.params)
        base = config.build(FlightParams, layered, path="params")
        base.vehicle = load_vehicle(self.vehicle)
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver: must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.speed_policy not in POLICIES:
            raise ConfigError(f"speed_policy: must be one of {', '.join(POLICIES)}, got {self.speed_policy!r}")
        check_options(self)
        base.controller = CONTROLLERS[self.controller]
        mpc = base.mpc
        mpc.solver = self.solver
        base.mpc = mpc
        base.speed_policy = POLICIES[self.speed_policy]
        if self.v_fixed_m_s is not None:
            base.fixed_speed_m_s = float(self.v_fixed_m_s)
        base.seed = int(self.seed)
        base.clock = ClockMode.realtime if (self.realtime or self.connect) else ClockMode.lockstep
        try:
            base.validate()
        except ConfigError as e:
            raise ConfigError(f"params.{e}") from None
        return base

    def world(self):
        if self.tunnel_file is not None:
            return make_world(tunnel_file=self.tunnel_file)
        return make_world(tunnel=self.tunnel or "sloped")

    @property
    def world_name(self) -> str:
        return Path(self.tunnel_file).stem if self.tunnel_file else (self.tunnel or "sloped")


def controller_gains_file(controller: str) -> Path:
    return config.CONFIG_DIR / "controllers" / f"{controller}.yaml"


merge_params = config.merge_nested  # mission params on top of tuned gains

# The MDNMPC's tuned cost weights (configs/controllers/mdnmpc-indi.yaml: the cross-track weight)
# are every MDNMPC controller's, so a baseline differs from DAPCF only in what it is named for.
SHARED_GAINS = {"mdnmpc": "mdnmpc-indi", "mdnmpc-integral": "mdnmpc-indi"}


def controller_gains(controller: str) -> dict:
    """The ``params`` of configs/controllers/<controller>.yaml (tuned gains), on top of those of
    the controller it shares gains with (SHARED_GAINS), or {}."""
    shared = controller_gains(SHARED_GAINS[controller]) if controller in SHARED_GAINS else {}
    path = controller_gains_file(controller)
    if not path.exists():
        return shared
    data = config.load_yaml(path)
    if set(data) - {"params"} or not isinstance(data.get("params", {}), dict):
        raise ConfigError(f"{path}: must hold only a 'params' mapping")
    return merge_params(shared, dict(data.get("params") or {}))



@dataclass
class FlightResult:
    summary: dict
    telemetry: dict
    events: list
    log_path: Optional[Path]
    plot_path: Optional[Path]


def summary_dict(s) -> dict:
    out = {k: getattr(s, k) for k in SUMMARY_KEYS}
    for k, v in out.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
    out["reason"] = s.reason
    out["refused"] = s.refused
    out["min_map_distance_m"] = s.min_map_distance_m if math.isfinite(s.min_map_distance_m) else None
    out["min_clearance_outside_m"] = (s.min_clearance_outside_m if math.isfinite(s.min_clearance_outside_m)
                                      else None)
    out["flight_time_s"] = s.flight_time_s
    out["replans"] = s.replans
    out["max_tracking_error_m"] = s.max_tracking_error_m if math.isfinite(s.max_tracking_error_m) else None
    out["max_velocity_error_m_s"] = s.max_velocity_error_m_s if math.isfinite(s.max_velocity_error_m_s) else None
    out["loops"] = {l.name: {"steps": l.steps, "deadline_misses": l.deadline_misses,
                             "mean_latency_ms": l.mean_latency_ms, "max_latency_ms": l.max_latency_ms}
                    for l in s.loops}
    return out


def run_flight(cfg: FlightConfig, progress: bool = False, drain_period_s: float = 0.25, world=None,
               trajectory=None, effects=(), write_log: bool = True) -> FlightResult:
    """Fly one mission (the tunnel of ``cfg``, or ``trajectory`` in ``world``) and write its log
    and figure.

    The flight runs in C++ threads; this thread only drains the recorder into the log. A failed
    flight (collision, abort, exception in a loop) still writes everything it recorded.
    """
    params = cfg.flight_params()
    if world is None:
        world = cfg.world()
    if trajectory is not None:
        mission = params.mission
        mission.kind = MissionKind.trajectory
        params.mission = mission
    vlink = None
    if cfg.connect:  # a MAVLink vehicle (dapcf.link); its own thread feeds the ExternalVehicle
        from .link import LinkParams, VehicleLink, resolve_key

        if cfg.link_mode not in LINK_MODES:
            raise ConfigError(f"link_mode: must be one of {', '.join(LINK_MODES)}, got {cfg.link_mode!r}")

        # The link's failsafe bound (DESIGN): no telemetry for > telemetry_timeout_s
        # (50 ms) trips the supervisor's stream watchdogs.
        # Odometry samples also age by the sensor's own latency and period.
        mission = params.mission
        odo = params.sim.simulator.sensors.odometry
        for name, bound in (("imu_timeout_s", 0.05), ("rotor_speed_timeout_s", 0.05),
                            ("odometry_timeout_s", 0.05 + odo.latency_s + 1.0 / odo.rate_hz)):
            setattr(mission, name, max(getattr(mission, name), bound))
        params.mission = mission
        try:
            key = resolve_key(cfg.key, cfg.insecure)
            # The LiDAR's mount is the one the mission describes (params.sim.lidar): a Mid-360's
            # points arrive in its own frame.
            lidar = params.sim.lidar
            lp = LinkParams(mode=cfg.link_mode, lidar_input=cfg.lidar_input, lidar_listen=cfg.lidar_listen,
                            lidar_source=cfg.lidar_source,
                            lidar_mount_position_B=tuple(float(x) for x in lidar.mount_position_B),
                            lidar_mount_rpy_deg=tuple(float(x) for x in lidar.mount_rpy_deg))
            vlink = VehicleLink(cfg.connect, key, params.vehicle, params=lp)
            vlink.start()
        except (ValueError, OSError, TimeoutError) as e:
            raise ConfigError(f"connect: {e}") from None
        # A real site is its corridor (the tunnel file), not a simulated world.
        from ._core import FlightSite
        from .tunnels import load_corridor

        if trajectory is None:
            site = FlightSite.from_corridor(load_corridor(cfg.tunnel_file or cfg.tunnel or "sloped"), cfg.world_name)
            fs = FlightSystem(site, params, vlink.vehicle)
        else:  # a trajectory in a scene: the scene's bounds
            fs = FlightSystem(world, params, vlink.vehicle)
    else:
        fs = FlightSystem(world, params)
    if trajectory is not None:
        fs.set_trajectory(trajectory)
    for e in effects:
        fs.add_effect(e)
    # The plant this flight flies (a MAVLink vehicle is its own plant: none drawn).
    realisation = None if cfg.connect else realisation_record(cfg, params)
    log_path = None
    log = None
    if write_log:
        log_path = Path(cfg.log) if cfg.log else default_log_path(cfg)
        log = open_log(cfg.log_format, log_path)
        log.write_metadata("dapcf.provenance", provenance(cfg, realisation))
        log.write_scene(world)
        log.write_vehicle(params.vehicle)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(params.mission.max_duration_s, 1), unit="sim s", file=sys.stderr,
                   bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}] {postfix}")

    def drain():
        tel = fs.drain_telemetry()
        if log is not None:
            # The sparse topics go first: a process killed while the (long) telemetry write runs
            # then loses only the tail of this drain's telemetry, not a map or plan stamped
            # before the telemetry that did reach the file.
            log.write_events(fs.drain_events())
            log.write_plans(fs.drain_plans())
            log.write_maps(fs.drain_maps())
            if vlink is not None:
                log.write_link(*vlink.drain_stats(), epoch_s=vlink.vehicle.stats.epoch_monotonic_s)
            log.write_telemetry(tel)
            log.flush()
        if bar is not None and len(tel["t_s"]):
            bar.n = round(float(tel["t_s"][-1]), 1)
            bar.set_postfix_str(PHASES.get(int(tel["phase"][-1]), ""))
            bar.refresh()

    # The drains allocate many short-lived objects on the flight's cores; reference counting
    # frees them, and the cyclic collector's passes (≈ 1.5 % of a flight) wait until it is over.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    fs.start()
    try:
        while not fs.finished:
            time.sleep(drain_period_s)
            drain()
    except BaseException:
        fs.request_stop()
        raise
    finally:
        s = fs.wait()
        if gc_was_enabled:
            gc.enable()
        drain()
        if vlink is not None:
            vlink.stop()
        if log is not None:
            log.close()
        if bar is not None:  # the bar counts against the timeout; a flight that ended is 100 % done
            if bar.n > 0:
                bar.total = bar.n
                bar.refresh()
            bar.close()
    tel = fs.telemetry_history()
    summary = summary_dict(s)
    summary["realisation"] = realisation
    plot_path = None
    if cfg.plot:
        from .plots import flight_figure

        plot_path = Path(cfg.plot)
        plot_path.parent.mkdir(parents=True, exist_ok=True)
        flight_figure(world, tel, plot_path, title=f"{cfg.world_name}, {cfg.controller}, {cfg.speed_policy}, seed {cfg.seed}",
                      summary=summary)
    return FlightResult(summary=summary, telemetry=tel, events=fs.event_history(), log_path=log_path, plot_path=plot_path)


# FlightParams fields that the mission file's top-level options set (FlightConfig.flight_params).
_TOP_LEVEL_PARAMS = ("controller", "speed_policy", "fixed_speed_m_s", "seed", "clock", "vehicle")


def effective_mission_yaml(cfg: FlightConfig) -> str:
    """The flight of ``cfg`` as a mission file: the top-level options and every FlightParams
    field with its effective value (defaults and overrides merged), so that
    ``fly --mission`` on it flies the same flight."""
    import yaml

    params = config.to_dict(cfg.flight_params())
    for k in _TOP_LEVEL_PARAMS:
        params.pop(k, None)
    top: dict[str, Any] = {}
    if cfg.tunnel_file:
        top["tunnel_file"] = str(cfg.tunnel_file)
    else:
        top["tunnel"] = cfg.tunnel or "sloped"
    flown = cfg.flight_params()
    top.update(vehicle=str(cfg.vehicle), controller=cfg.controller, solver=cfg.solver, perception=cfg.perception,
               speed_policy=cfg.speed_policy, v_fixed_m_s=float(flown.fixed_speed_m_s), seed=int(cfg.seed),
               realisation=cfg.realisation, realtime=bool(cfg.realtime), params=params)
    head = ("# Effective mission (python -m dapcf.fly --print-config): every parameter with the value the flight\n"
            "# uses. params holds FlightParams; its controller, speed policy, speed, seed, clock and vehicle\n"
            "# come from the top-level options above it.\n")
    return head + yaml.safe_dump(top, sort_keys=False, default_flow_style=None, width=100)


def git_commit() -> str:
    """The source tree's commit (with "-dirty" for uncommitted changes), or "unknown"."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "") if head else "unknown"


def _cpu_model() -> str:
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def realisation_record(cfg: FlightConfig, params: FlightParams) -> dict:
    """The profile and the drawn plant of a simulated flight (the --json summary's ``realisation``)."""
    return {"profile": cfg.realisation, "seed": int(cfg.seed),
            "drawn": realisations.drawn(params.vehicle, params.sim.simulator.realisation, cfg.seed)}


def provenance(cfg: FlightConfig, realisation: Optional[dict] = None) -> dict:
    """How a flight was made: seed, site, vehicle, the merged parameters (as a mission file that
    flies the same flight), the drawn plant (JSON), the source commit, the core's build and the CPU."""
    import platform

    from . import _core

    build = dict(getattr(_core, "build_info", {}))
    return {"seed": cfg.seed, "tunnel": cfg.tunnel_file or cfg.tunnel or "", "vehicle": cfg.vehicle,
            "controller": cfg.controller, "solver": cfg.solver, "speed_policy": cfg.speed_policy,
            "mission_yaml": effective_mission_yaml(cfg), "realisation": json.dumps(realisation),
            "git_commit": git_commit(),
            "build": json.dumps(build, sort_keys=True), "cpu": _cpu_model(), "machine": platform.machine(),
            "python": platform.python_version()}


def default_log_path(cfg: FlightConfig) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    suffix = "" if cfg.log_format == "ros2" else ".mcap"  # a ROS 2 bag is a folder
    path = Path("runs") / f"flight-{cfg.world_name}-seed{cfg.seed}-{stamp}{suffix}"
    path.parent.mkdir(parents=True, exist_ok=True)  # the default folder is ours to make
    return path


def check_log_path(path: Path, log_format: str) -> None:
    """A log named by the user goes into a folder that exists (a typo must not create folders)."""
    if log_format not in LOG_FORMATS:
        raise ConfigError(f"log_format: must be one of {', '.join(LOG_FORMATS)}, got {log_format!r}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"log: {parent}: no such directory (create it first)")
    if log_format == "ros2" and path.exists():
        raise ConfigError(f"log: {path}: exists; a ROS 2 bag is written into a new folder")
    if log_format == "mcap" and path.is_dir():
        raise ConfigError(f"log: {path}: is a directory")


def open_log(log_format: str, path: Path):
    """The flight's log writer: Foxglove MCAP (dapcf.flightlog) or a ROS 2 bag (dapcf.ros2log)."""
    check_log_path(path, log_format)
    if log_format == "ros2":
        from .ros2log import Ros2Log

        return Ros2Log(path, PHASES)
    from .flightlog import FlightLog

    return FlightLog(path, PHASES)


def load_mission_file(path: str) -> dict:
    """A mission file's options, each checked (its ``params`` built as FlightParams), every error
    naming the file and the field."""
    limits.check_path(path, "--mission")

    def load() -> dict:
        data = config.load_yaml(path)
        try:
            m = MissionFile.model_validate(dict(data)).model_dump(exclude_none=True)
        except pydantic.ValidationError as e:
            err = e.errors()[0]
            loc = limits.clip(".".join(str(x) for x in err["loc"]), 200)
            if err["type"] == "extra_forbidden":
                raise ConfigError(f"{loc}: unknown field") from None
            raise ConfigError(f"{loc}: {limits.clip(err['msg'].lower(), 120)}") from None
        probe = FlightConfig(**{k: v for k, v in m.items() if k != "params"})
        check_options(probe)
        from .tunnels import TUNNEL_DIR, _resolve
        for key in ("tunnel", "tunnel_file"):
            if key in m:
                _resolve(m[key], TUNNEL_DIR, key)
        if "vehicle" in m:
            from .vehicles import vehicle_file
            vehicle_file(m["vehicle"])
        config.build(FlightParams, m.get("params"), path="params")
        return m
    return config.in_file(path, load)


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, FlightConfig]:
    ap = limits.ArgumentParser(prog="python -m dapcf.fly", description=__doc__.split("\n\n")[0],
                               epilog=__doc__.split("\n\n", 1)[1])
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--tunnel", choices=tunnel_names(), help="paper tunnel preset (default sloped)")
    where.add_argument("--tunnel-file", metavar="FILE", help="tunnel YAML file (see configs/tunnels)")
    ap.add_argument("--mission", metavar="FILE", help="mission YAML file; options below override it")
    ap.add_argument("--vehicle", metavar="FILE", help=f"vehicle YAML file or preset (default {DEFAULT_VEHICLE})")
    ap.add_argument("--speed-policy", choices=list(POLICIES), help="adaptive (DAPCF) or fixed speed")
    ap.add_argument("--v-fixed", type=float, metavar="M_S", help="speed of the fixed policy [m/s]")
    ap.add_argument("--controller", choices=list(CONTROLLERS), help="mdnmpc-indi (full DAPCF); baselines: mdnmpc (the paper's), mdnmpc-integral, "
                    "se3-tuned, se3-integral, pid-cascade")
    ap.add_argument("--solver", choices=SOLVERS, help="MDNMPC back end")
    ap.add_argument("--perception", choices=list(PERCEPTION), help="ideal (16-line instantaneous scan, truth-plus-noise "
                    "odometry, observer prediction; the default for now) or realistic (Livox Mid-360, LIO odometry "
                    "model, error-state Kalman filter; docs/perception.md)")
    ap.add_argument("--seed", type=int, help="random seed of the simulation (and of the drawn plant)")
    ap.add_argument("--realisation", metavar="PROFILE", help="how the simulated plant differs from the vehicle file: "
                    f"a profile of configs/realisations.yaml ({', '.join(realisations.profile_names())}; "
                    f"default {realisations.DEFAULT_REALISATION})")
    ap.add_argument("--log", metavar="FILE.mcap", help="flight log (default runs/flight-*.mcap); its folder must exist")
    ap.add_argument("--log-format", choices=LOG_FORMATS, help="mcap: Foxglove schemas (default); ros2: a ROS 2 bag "
                    "folder (MCAP storage, CDR, standard message types; docs/ros2.md)")
    ap.add_argument("--plot", metavar="FILE.png", help="write the paper-style figure")
    ap.add_argument("--report", metavar="FILE.html", help="write the flight's web page from its log (dapcf.report)")
    ap.add_argument("--realtime", action="store_true", default=None, help="wall-clock loops instead of lockstep")
    ap.add_argument("--connect", metavar="URL", help="fly a MAVLink vehicle (udp:127.0.0.1:PORT, see dapcf.link); "
                                                     "implies --realtime")
    ap.add_argument("--key", metavar="FILE", help="MAVLink signing key file for --connect")
    ap.add_argument("--insecure", action="store_true", default=None, help="--connect without MAVLink signing")
    ap.add_argument("--link-mode", choices=LINK_MODES, help="--connect: rotor (per-rotor commands to "
                    "firmware/ardupilot/dapcf_rotor.lua, default) or attitude (SET_ATTITUDE_TARGET body rates + "
                    "thrust for stock ArduPilot)")
    ap.add_argument("--lidar-input", choices=LIDAR_INPUTS, help="--connect: datagram (our HMAC-tagged scans, "
                    "default) or livox-sdk2 (a Livox Mid-360's SDK2 point packets, parsed in C++; the mount is "
                    "params.sim.lidar.mount_position_B / mount_rpy_deg; docs/link.md)")
    ap.add_argument("--lidar-listen", metavar="HOST:PORT", help="--connect: the LiDAR socket (default: the "
                    "MAVLink host, any port, announced to the vehicle); a Mid-360 sends to 192.168.1.50:56301")
    ap.add_argument("--lidar-source", metavar="HOST", help="--connect: accept LiDAR packets from this IPv4 "
                    "address only (the Mid-360's own, 192.168.1.1XX)")
    ap.add_argument("--json", action="store_true", help="print one JSON object with the summary")
    ap.add_argument("--print-config", action="store_true",
                    help="print the effective mission (every parameter, merged) as a mission YAML file and exit")
    args = ap.parse_args(argv)
    cfg = FlightConfig()
    if args.mission:
        m = load_mission_file(args.mission)
        if "tunnel" in m or "tunnel_file" in m:
            cfg.tunnel, cfg.tunnel_file = m.pop("tunnel", None), m.pop("tunnel_file", None)
            if cfg.tunnel and cfg.tunnel_file:
                raise ConfigError(f"{args.mission}: give tunnel or tunnel_file, not both")
        for k, v in m.items():
            setattr(cfg, k, v)
    if args.tunnel:
        cfg.tunnel, cfg.tunnel_file = args.tunnel, None
    if args.tunnel_file:
        cfg.tunnel, cfg.tunnel_file = None, args.tunnel_file
    for name, attr in (("vehicle", "vehicle"), ("speed_policy", "speed_policy"), ("v_fixed", "v_fixed_m_s"),
                       ("controller", "controller"), ("solver", "solver"), ("perception", "perception"),
                       ("seed", "seed"),
                       ("realisation", "realisation"), ("log", "log"), ("log_format", "log_format"),
                       ("plot", "plot"), ("realtime", "realtime"), ("connect", "connect"), ("key", "key"),
                       ("insecure", "insecure"), ("link_mode", "link_mode"), ("lidar_input", "lidar_input"),
                       ("lidar_listen", "lidar_listen"), ("lidar_source", "lidar_source")):
        v = getattr(args, name)
        if v is not None:
            setattr(cfg, attr, v)
    check_options(cfg, {"v_fixed_m_s": "--v-fixed", "seed": "--seed", "tunnel_file": "tunnel_file (--tunnel-file)",
                        "vehicle": "vehicle (--vehicle)", "log": "--log", "plot": "--plot", "key": "--key"})
    if args.report is not None:
        limits.check_path(args.report, "--report")
    return args, cfg


def print_summary(summary: dict, result: FlightResult, out=sys.stdout) -> None:
    rows = [("result", "success" if summary["success"] else "FAILED: " + summary["reason"])]
    fmt = {"duration_s": "{:.2f} s", "avg_speed_m_s": "{:.3f} m/s", "max_speed_m_s": "{:.3f} m/s",
           "avg_disturbance": "{:.3f}", "v_max_min_m_s": "{:.3f} m/s",
           "v_max_mean_m_s": "{:.3f} m/s", "min_clearance_m": "{:.3f} m", "tracking_rmse_m": "{:.4f} m",
           "odometry_error_rms_m": "{:.4f} m", "odometry_error_max_m": "{:.4f} m", "degenerate_time_fraction": "{:.3f}",
           "realtime_factor": "{:.1f}x"}
    for k in SUMMARY_KEYS[1:]:
        v = summary[k]
        rows.append((k, "n/a" if v is None else fmt.get(k, "{}").format(v)))
    rows.append(("replans", str(summary["replans"])))
    if result.log_path:
        rows.append(("log", str(result.log_path)))
    if result.plot_path:
        rows.append(("plot", str(result.plot_path)))
    w = max(len(k) for k, _ in rows)
    print("-" * (w + 40), file=out)
    for k, v in rows:
        print(f"{k:<{w}}  {v}", file=out)
    print("-" * (w + 40), file=out)


def main(argv: Optional[list[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args, cfg = parse_args(argv)
        if args.print_config:
            print(effective_mission_yaml(cfg), end="")
            return 0
        if args.report:
            from .report import check_report_path, fly_report
            check_report_path(args.report)
            if cfg.log_format != "mcap":
                raise ConfigError("--report: the page is made from the Foxglove MCAP log; "
                                  "use it with --log-format mcap")
        result = run_flight(cfg, progress=not args.json)
        if args.report:  # failed flights too: the page shows why
            fly_report(cfg, result, args.report)
    except ConfigError as e:
        print(limits.one_line(f"dapcf.fly: {e}"), file=sys.stderr)
        return 2
    except OSError as e:  # a log, figure or report that cannot be written
        where = limits.path_text(e.filename) if e.filename else "file"
        print(limits.one_line(f"dapcf.fly: {where}: {e.strerror or e}"), file=sys.stderr)
        return 2
    s = result.summary
    if args.json:
        print(json.dumps({k: s[k] for k in SUMMARY_KEYS} | {"reason": s["reason"], "refused": s["refused"],
                                                             "seed": cfg.seed, "git_commit": git_commit(),
                                                             "min_map_distance_m": s["min_map_distance_m"],
                                                             "min_clearance_outside_m": s["min_clearance_outside_m"],
                                                             "log": str(result.log_path) if result.log_path else None,
                                                             "realisation": s["realisation"]}))
    else:
        print_summary(s, result)
    if not s["success"]:
        print(f"dapcf.fly: flight failed: {s['reason']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
