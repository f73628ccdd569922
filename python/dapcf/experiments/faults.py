"""The fault campaign: ``python -m dapcf.experiments faults --trials N --json``.

Each fault class is injected at a random (seeded) time while the vehicle is inside a paper
tunnel, and every flight is judged by its outcome: a collision, a safe stop (no collision, the
mission not completed, the flight ended by the supervisor's own rule rather than a time limit
or a loop failure), the mission completed, NaN rotor commands, and the detection time (from the
injection to the first reaction event of the supervisor, its watchdogs or the link).

In-process classes fly in lockstep (bit-reproducible): trial i flies tunnel TUNNELS[i % 3] with
seed S + i. The link classes fly in real time over the two-process path (``python -m
dapcf.vehicle`` + the companion ``run_flight(--connect)``), in the straight tunnel: a stall stops
the vehicle process (SIGSTOP, resumed by SIGCONT after the stall), link loss turns the vehicle's
transmitter off for good; their times count from the companion's take-over.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .stats import wilson_ci

TUNNELS = ("straight", "sloped", "curved")
# Lockstep classes: the FlightParams.faults fields each sets, given the injection time t.
IN_PROCESS = {
    "odometry_nan": lambda t: {"odometry_nan_after_s": t, "odometry_nan_duration_s": 0.5},
    "odometry_jump": lambda t: {"odometry_jump_after_s": t, "odometry_jump_m": [0.0, 0.2, 0.0]},
    "lidar_blackout": lambda t: {"lidar_blackout_after_s": t, "lidar_blackout_duration_s": 1.0},
    "imu_saturation": lambda t: {"imu_saturation_after_s": t, "imu_saturation_duration_s": 0.3},
    "mpc_failure": lambda t: {"mpc_failure_after_s": t, "mpc_failure_duration_s": 1.0},
    "planner_failure": lambda t: {"planner_failure_after_s": t, "planner_failure_duration_s": 1.0},
    "rotor_70pct": lambda t: {"rotor_loss_after_s": t, "rotor_loss_index": 0, "rotor_loss_thrust_ratio": 0.7},
}
LINK = {"link_stall_50ms": {"link": "stall", "ms": 50.0}, "link_stall_200ms": {"link": "stall", "ms": 200.0},
        "link_stall_1000ms": {"link": "stall", "ms": 1000.0}, "link_loss": {"link": "loss"}}
CLASSES = tuple(IN_PROCESS) + tuple(LINK)
REACTION_SOURCES = ("watchdog", "supervisor", "link")
# Supervisor events that answer a fault (a normal phase change, e.g. "left the tunnel", is none).
REACTION_WORDS = ("emergency", "fallback", "hold", "abort", "INDI", "imminent", "no passage", "geofence")


def is_reaction(source: str, text: str) -> bool:
    return source in ("watchdog", "link") or (source == "supervisor" and any(w in text for w in REACTION_WORDS))
NOT_A_STOP = ("mission time limit", "loop failure", "stop requested")
LINK_TUNNEL = "straight"
# The link faults start this long after the take-over: inside the straight tunnel in the
# nominal link flights (entry ≈ 3 s after take-off, ≈ 6.5 s through, docs/link.md), drawn in
# [LINK_WINDOW_S[0], LINK_WINDOW_S[1]].
LINK_WINDOW_S = (3.5, 7.5)


def _rng(seed: int, cls: str, trial: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), CLASSES.index(cls), int(trial)])


def in_tunnel_window(tunnel: str, seed: int) -> tuple:
    """[t_in, t_out] of the nominal flight (same tunnel and seed) inside the tunnel, from its
    true tunnel progress; the injections are drawn inside it, 0.3 s from either end."""
    from ..fly import FlightConfig, run_flight

    res = run_flight(FlightConfig(tunnel=tunnel, seed=int(seed)), write_log=False)
    tel = res.telemetry
    s, t = np.asarray(tel["tunnel_s_m"], dtype=float), np.asarray(tel["t_s"], dtype=float)
    from ..tunnels import load_corridor

    length = float(load_corridor(tunnel).length)
    inside = np.isfinite(s) & (s >= 0.0) & (s <= length)
    if not inside.any():
        raise RuntimeError(f"{tunnel}: the nominal flight of seed {seed} never entered the tunnel")
    return float(t[inside][0]) + 0.3, float(t[inside][-1]) - 0.3


def specs(trials: int, seed: int, classes: Sequence[str] = CLASSES) -> list:
    """One task dict per flight: the in-process classes with their injection time inside the
    nominal flight's tunnel window, the link classes with their time after the take-over."""
    windows: dict = {}
    out = []
    for cls in classes:
        for i in range(trials):
            r = _rng(seed, cls, i)
            if cls in IN_PROCESS:
                tunnel = TUNNELS[i % len(TUNNELS)]
                key = (tunnel, seed + i)
                if key not in windows:
                    windows[key] = in_tunnel_window(tunnel, seed + i)
                a, b = windows[key]
                t = float(r.uniform(a, b))
                out.append({"kind": "fault", "fault": cls, "tunnel": tunnel, "seed": seed + i, "inject_s": t,
                            "faults": IN_PROCESS[cls](t)})
            else:
                t = float(r.uniform(*LINK_WINDOW_S))
                out.append({"kind": "link_fault", "fault": cls, "tunnel": LINK_TUNNEL, "seed": seed + i,
                            "inject_s": t, **LINK[cls]})
    return out


def _outcome(summary: Mapping, tel: Mapping, events: Sequence, inject_s: float, collided: bool) -> dict:
    thrust = np.asarray(tel.get("thrust_cmd_N", np.zeros((0, 4))), dtype=float)
    # A command row that is NaN before the first command exists is not a command; count the
    # rows after the first finite one.
    finite_rows = np.isfinite(thrust).all(axis=1) if thrust.size else np.zeros(0, bool)
    first = int(np.argmax(finite_rows)) if finite_rows.any() else len(finite_rows)
    nan_commands = int((~finite_rows[first:]).sum())
    reactions = [float(t) for t, src, text in events if is_reaction(src, text) and float(t) >= inject_s]
    detect_ms = 1e3 * (reactions[0] - inject_s) if reactions else None
    completed = bool(summary.get("success")) and not collided
    reason = str(summary.get("reason") or "")
    safe = not collided and not completed and not any(reason.startswith(x) for x in NOT_A_STOP)
    return {"collided": bool(collided), "completed": completed, "safe_stop": safe, "nan_commands": nan_commands,
            "detect_ms": detect_ms, "reason": reason,
            "reaction": next((f"{src}: {text}" for t, src, text in events
                              if is_reaction(src, text) and float(t) >= inject_s), None)}


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def run_fault_task(spec: Mapping[str, Any]) -> dict:
    """One flight of the campaign (a task for experiments.runner.Runner)."""
    if spec["kind"] == "link_fault":
        return run_link_fault(spec)
    from ..fly import FlightConfig, run_flight

    cfg = FlightConfig(tunnel=spec["tunnel"], seed=int(spec["seed"]), params={"faults": dict(spec["faults"])})
    res = run_flight(cfg, write_log=False)
    s = res.summary
    return {"spec": dict(spec), "metrics": _outcome(s, res.telemetry, res.events, float(spec["inject_s"]),
                                                    bool(s["collided"]))}


def run_link_fault(spec: Mapping[str, Any], log: Optional[str] = None) -> dict:
    """A real-time flight over the link with the vehicle process stalled or its link lost.
    The companion's injection time is the take-over time plus inject_s (the vehicle times the
    fault from the first accepted command, which the companion sends at its flight's start)."""
    from .. import link as L
    from ..fly import FlightConfig, run_flight

    with tempfile.TemporaryDirectory(prefix="dapcf-faults-") as tmp:
        key = Path(tmp) / "mavlink.key"
        L.write_key(key)
        port = _free_udp_port()
        cmd = [sys.executable, "-m", "dapcf.vehicle", "--listen", f"udp:127.0.0.1:{port}", "--key", str(key),
               "--tunnel", spec["tunnel"], "--seed", str(int(spec["seed"])), "--duration", "60", "--json",
               "--fault-after-s", f"{float(spec['inject_s']):.3f}"]
        cmd += ["--fault-stall-ms", f"{float(spec['ms']):g}"] if spec["link"] == "stall" else ["--fault-link-loss"]
        veh = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
        try:
            time.sleep(1.5)  # the vehicle's start-up (imports, world) before the companion connects
            cfg = FlightConfig(tunnel=spec["tunnel"], seed=int(spec["seed"]), connect=f"udp:127.0.0.1:{port}",
                               key=str(key), log=log)
            res = run_flight(cfg, write_log=log is not None)
        finally:
            veh.terminate()
            try:
                vout, verr = veh.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                veh.kill()
                vout, verr = veh.communicate()
    lines = [x for x in vout.strip().splitlines() if x.startswith("{")]
    if not lines:
        raise RuntimeError(f"dapcf.vehicle wrote no record: {verr[-500:]}")
    record = json.loads(lines[-1])
    s = dict(res.summary)
    collided = bool(s["collided"]) or bool(record["collided"])
    m = _outcome(s, res.telemetry, res.events, float(spec["inject_s"]), collided)
    m["vehicle_collided"] = bool(record["collided"])
    m["vehicle_touched_down"] = bool(record.get("touched_down"))  # a first contact within its land-detector limits
    m["vehicle_min_clearance_m"] = record.get("min_clearance_m")
    m["vehicle_fc_stalls"] = record.get("fc_stalls")  # stalls the simulated flight controller's core flew
    m["vehicle_events"] = record.get("events", [])
    m["fault_events"] = record.get("fault_events", [])
    t0 = float(spec["inject_s"])
    m["companion_events"] = [(round(float(t), 3), src, text) for t, src, text in res.events
                             if t0 - 0.5 <= float(t) and src != "planner"][:60]
    return {"spec": dict(spec), "metrics": m}


def summarize(results: Sequence[Mapping]) -> dict:
    """Per class: flights, collisions, safe_stops, completed, nan_commands, detect_ms_median,
    with Wilson intervals on the rates."""
    out = {}
    for cls in CLASSES:
        rs = [r["metrics"] for r in results if r["spec"]["fault"] == cls]
        if not rs:
            continue
        n = len(rs)
        col = sum(m["collided"] for m in rs)
        safe = sum(m["safe_stop"] for m in rs)
        done = sum(m["completed"] for m in rs)
        det = [m["detect_ms"] for m in rs if m["detect_ms"] is not None]
        out[cls] = {"flights": n, "collisions": col, "collision_ci95": wilson_ci(col, n),
                    "safe_stops": safe, "safe_stop_ci95": wilson_ci(safe, n),
                    "completed": done, "completed_ci95": wilson_ci(done, n),
                    "nan_commands": int(sum(m["nan_commands"] for m in rs)),
                    "detect_ms_median": float(np.median(det)) if det else None, "detected": len(det),
                    "tunnels": sorted({r["spec"]["tunnel"] for r in results if r["spec"]["fault"] == cls}),
                    "reasons": sorted({m["reason"].split(" at (")[0].split(": free width")[0] for m in rs
                                       if not m["completed"]})}
    return out


def _ci(ci: Optional[list]) -> str:
    return "" if ci is None else f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}] %"


def faults_markdown(summary: Mapping, command: str = "python -m dapcf.experiments faults") -> str:
    """The campaign's table as a markdown section (for docs/results.md)."""
    lines = ["## Fault campaign", "",
             f"`{command}`: each fault injected at a random (seeded) time inside the tunnel; counts with 95 % "
             "Wilson intervals; detection = injection to the first event that answers the fault (a watchdog, the link, a supervisor hold, fallback, emergency or abort).", "",
             "| fault | tunnels | flights | collisions | safe stops | completed | NaN commands | detection median [ms] "
             "(detected) | outcomes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for cls, s in summary.items():
        det = "—" if s["detect_ms_median"] is None else f"{s['detect_ms_median']:.0f}"
        lines.append(f"| {cls} | {', '.join(s['tunnels'])} | {s['flights']} | {s['collisions']}{_ci(s['collision_ci95'])} "
                     f"| {s['safe_stops']}{_ci(s['safe_stop_ci95'])} | {s['completed']}{_ci(s['completed_ci95'])} "
                     f"| {s['nan_commands']} | {det} ({s['detected']}) | {'; '.join(s['reasons']) or '—'} |")
    return "\n".join(lines) + "\n"
