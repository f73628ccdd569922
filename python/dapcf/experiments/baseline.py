"""The ablation's independent baseline: RotorPy's SE3 geometric controller (Lee et al. 2010)
flying a DAPCF flight's planned reference in OUR simulator.

The reference is the one the DAPCF flight followed (p, v, a from its telemetry at 100 Hz, from
take-off to the end of the hover at the goal), so both controllers fly the same plan through the
same tunnel. The loop runs at the controller rate (100 Hz): RotorPy's ``SE3Control`` is
configured for our vehicle (``dapcf.bench.sim.rotorpy_params``: mass, inertia, rotor positions
and yaw signs in our rotor order, k_eta = k_n·(60/2π)²), reads the true state (no estimator: a
favour to the baseline) and commands rotor speeds; they become rotor thrusts T = k_eta ω²,
clipped to the vehicle's limits, held for 10 physics steps of ``dapcf._core.Simulator`` with the
world's ``AerodynamicEffect`` (the same near-wall aerodynamics, turbulence and fans as the DAPCF
flight, same seed) and checked every physics step by a ``CollisionChecker``. RotorPy's default
gains are used unchanged: the baseline is the controller as its authors ship it.

Success: no collision, the tunnel traversed (exit reached) and the vehicle within the mission's
goal tolerance of the goal at the end of the reference.
"""
from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

CONTROL_PERIOD_S = 0.01
HOLD_AFTER_S = 1.0     # the last reference point is held this long after the reference ends


def _reference_at(ref: Mapping[str, np.ndarray], t: float):
    """Linear interpolation of the 100 Hz reference (exact at the control ticks)."""
    ts = ref["t_s"]
    if t <= ts[0]:
        return ref["p"][0], ref["v"][0], ref["a"][0]
    if t >= ts[-1]:
        return ref["p"][-1], np.zeros(3), np.zeros(3)
    k = int(np.searchsorted(ts, t, side="right")) - 1
    w = (t - ts[k]) / (ts[k + 1] - ts[k])
    return tuple((1 - w) * ref[key][k] + w * ref[key][k + 1] for key in ("p", "v", "a"))


def _yaw_of(q_wxyz: np.ndarray) -> float:
    w, x, y, z = q_wxyz
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def run_se3(spec: Mapping[str, Any]) -> dict:
    from rotorpy.controllers.quadrotor_control import SE3Control

    from .._core import (AerodynamicEffect, CollisionChecker, FlightSystem, Simulator, VehicleState,
                         summarize_flight)
    from ..bench.sim import RPM_PER_RAD_S, rotorpy_params
    from ..fly import FlightConfig

    from ..realisations import DEFAULT_REALISATION

    cfg = FlightConfig(tunnel=spec["tunnel"], controller="mdnmpc-indi", seed=int(spec["seed"]),
                       realisation=spec.get("realisation", DEFAULT_REALISATION), params=dict(spec.get("params", {})))
    params = cfg.flight_params()
    world = cfg.world()
    vehicle = params.vehicle
    goal = np.asarray(FlightSystem(world, params).goal_W)
    ref = {k: np.asarray(v, dtype=float) for k, v in spec["reference"].items() if k in ("t_s", "p", "v", "a")}
    if len(ref["t_s"]) < 2:
        raise ValueError("reference: needs at least two samples")
    yaw = float(spec["reference"].get("yaw_rad", 0.0))

    simp = params.sim.simulator
    simp.sensors_enabled = False
    sim = Simulator(vehicle, simp)
    aero_on = params.sim.aero_enabled
    if aero_on:
        sim.add_effect(AerodynamicEffect(world, vehicle, params.sim.aero))
    collision = CollisionChecker(world, vehicle, params.sim.collision)
    initial = VehicleState.hover(ref["p"][0], vehicle.hover_thrust_per_rotor_N())
    initial.q_WB = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    sim.reset(initial, int(params.seed))
    collision.reset()

    ctrl = SE3Control(rotorpy_params(vehicle))
    k_eta = vehicle.thrust_coeff_N_per_rpm2 * RPM_PER_RAD_S**2
    t_lo, t_hi = vehicle.rotor_thrust_min_N, vehicle.rotor_thrust_max_N
    steps = max(1, int(round(CONTROL_PERIOD_S / sim.dt)))
    L = world.tunnel_length
    t_end = float(ref["t_s"][-1]) + HOLD_AFTER_S
    rows: dict[str, list] = {k: [] for k in ("t_s", "p_true", "v_true", "p_ref", "v_ref", "tunnel_s_m")}
    force = []
    diverged = False
    start = time.perf_counter()
    t = 0.0
    while t < t_end and not collision.collided:
        s = sim.state
        p, v = np.asarray(s.p_W), np.asarray(s.v_W)
        if not (np.all(np.isfinite(p)) and np.linalg.norm(p - goal) < 50.0):
            diverged = True
            break
        q = np.asarray(s.q_WB)
        pr, vr, ar = _reference_at(ref, t)
        state = {"x": p, "v": v, "q": np.array([q[1], q[2], q[3], q[0]]), "w": np.asarray(s.w_B)}
        flat = {"x": pr, "x_dot": vr, "x_ddot": ar, "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3),
                "yaw": yaw, "yaw_dot": 0.0, "yaw_ddot": 0.0}
        u = ctrl.update(t, state, flat)
        w_cmd = np.maximum(np.asarray(u["cmd_motor_speeds"], dtype=float), 0.0)
        sim.set_rotor_command(np.clip(k_eta * w_cmd**2, t_lo, t_hi))
        for _ in range(steps):
            sim.step()
            collision.step(sim.time, sim.state)
            if collision.collided:
                break
        t = sim.time
        s = sim.state
        p = np.asarray(s.p_W)
        pr, vr, _ = _reference_at(ref, t)  # the reference at the state's own time
        # Copies: the state's arrays are views into the simulator, which the next step overwrites.
        for key, val in (("t_s", t), ("p_true", np.array(p)), ("v_true", np.array(s.v_W)), ("p_ref", np.array(pr)),
                         ("v_ref", np.array(vr)),
                         ("tunnel_s_m", world.project(p).s_m if world.has_tunnel else math.nan)):
            rows[key].append(val)
        force.append(float(np.linalg.norm(np.asarray(sim.true_disturbance.force_W))))
    wall = time.perf_counter() - start
    tel = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    m = summarize_flight(tel, tunnel=bool(world.has_tunnel), tunnel_length_m=float(L)) if len(tel["t_s"]) else {}
    traversed = bool(m.get("traversed"))
    in_tunnel = ((tel["t_s"] >= m["t_entry_s"]) & (tel["t_s"] < (m["t_exit_s"] if traversed else math.inf))
                 if m.get("t_entry_s") is not None else np.zeros(len(force), dtype=bool))
    p_final = np.asarray(sim.state.p_W)
    collided = bool(collision.collided)
    reached = bool(np.all(np.isfinite(p_final)) and np.linalg.norm(p_final - goal) < params.mission.goal_tolerance_m)
    success = (not collided) and (not diverged) and reached and traversed
    reason = ("collision" if collided else "diverged" if diverged else
              "did not traverse the tunnel" if not traversed else "missed the goal" if not reached else "reached the goal")
    return {"metrics": {
        "success": success, "collided": collided, "reached_goal": reached,
        "duration_s": m.get("duration_s"),
        "avg_speed_m_s": m.get("avg_speed_m_s"),
        "max_speed_m_s": m.get("max_speed_m_s"),
        "mean_true_force_N": float(np.mean(np.asarray(force)[in_tunnel])) if in_tunnel.any() else None,
        "tracking_rmse_m": m.get("tracking_rmse_m"),
        "max_tracking_error_m": m.get("max_tracking_error_m"),
        "flight_time_s": t, "reason": reason, "wall_s": wall,
        "min_clearance_m": None,
    }}
