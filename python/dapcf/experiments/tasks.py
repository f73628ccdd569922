"""One experiment task = one flight, a pure function of its arguments.

A task is a plain dict (``kind`` plus the flight's arguments); :func:`run_task` flies it in
lockstep simulated time and returns a plain dict (``spec``, ``metrics``, optionally ``series``
for figures and ``reference`` for the SE3 baseline). Nothing depends on which process, thread
or machine runs it: the flight is bit-reproducible for its seed, so a batch gives the same
numbers on a local pool or on a Dask cluster.

Kinds:
- ``tracking``: a hover / circle / lemniscate trajectory mission in its room scene
  (``experiment``, ``controller``, ``seed``, ``height_m`` and ``duration_s`` for hover).
- ``tunnel``: a DAPCF tunnel mission (``tunnel``, ``controller``, ``speed_policy``,
  ``v_fixed_m_s``, ``seed``).
- ``se3``: RotorPy's SE3 controller flying a DAPCF flight's reference (``tunnel``, ``seed``,
  ``reference``; see :mod:`dapcf.experiments.baseline`).
- ``generated``: a DAPCF mission in a generated tunnel (``family``, ``tunnel_seed``, or the fixed
  contraction's ``contraction_m``, ``narrow_length_m``; see :mod:`dapcf.experiments.suite`).
"""
from __future__ import annotations

import math
import time
from typing import Any, Mapping, Optional

import numpy as np

from ..config import merge_nested as _merge
from ..fly import DEFAULT_PERCEPTION
from ..realisations import DEFAULT_REALISATION

SCENES = {"hover": "wall-room", "circle": "circle-room", "lemniscate": "lemniscate-room"}
SETTLE_HOVER_S = 2.0     # hover: errors measured after this much of the hold (observer start-up),
                         # or after a quarter of a shorter hold
SERIES_RATE_HZ = 50.0    # figure series are kept at this rate


def _finite(x) -> Optional[float]:
    x = float(x)
    return x if math.isfinite(x) else None


def _rows(a: np.ndarray, keep: np.ndarray) -> list:
    return np.asarray(a)[keep].tolist()


def _downsample(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of samples at about ``rate_hz`` (telemetry is at the supervisor rate)."""
    if len(t) < 2:
        return np.arange(len(t))
    dt = float(np.median(np.diff(t)))
    step = max(1, int(round(1.0 / (rate_hz * dt))))
    return np.arange(0, len(t), step)


def tracking_trajectory(spec: Mapping[str, Any]):
    """The trajectory and measured window of a tracking task."""
    from . import trajectories as T

    exp = spec["experiment"]
    if exp == "hover":
        dur = float(spec["duration_s"])
        return T.hover_trajectory(float(spec["height_m"]), dur), min(SETTLE_HOVER_S, 0.25 * dur), dur
    if exp == "circle":
        tr = T.circle_trajectory()
    elif exp == "lemniscate":
        tr = T.lemniscate_trajectory()
    else:
        raise ValueError(f"experiment: unknown tracking experiment {exp!r}")
    return tr.trajectory, tr.measure_from_s, tr.measure_to_s


def tracking_metrics(tel: Mapping[str, np.ndarray], t0: float, t1: float) -> dict:
    """Errors of the true state against the reference over [t0, t1] (ground truth; the shared
    flight metrics, ``dapcf._core.summarize_flight``), and the observers' mean estimates there."""
    from .._core import summarize_flight

    t = tel["t_s"]
    sel = (t >= t0) & (t <= t1) & np.isfinite(tel["p_true"][:, 0]) & np.isfinite(tel["p_ref"][:, 0])
    if not sel.any():
        return {k: None for k in ("rmse_m", "mean_error_m", "std_error_m", "max_error_m", "max_vel_error_m_s",
                                  "mean_f_hat_z_N", "mean_f_hat_N", "mean_tau_hat_Nm", "mean_f_true_z_N", "samples")}
    m = summarize_flight(dict(tel), tunnel=False, t0_s=t0, t1_s=t1)
    f_hat, tau_hat, f_true = tel["f_hat_W"][sel], tel["tau_hat_B"][sel], tel["f_true_W"][sel]
    ok_f = np.isfinite(f_hat[:, 0])
    ok_t = np.isfinite(tau_hat[:, 0])
    return {
        "rmse_m": m["tracking_rmse_m"],
        "mean_error_m": m["mean_tracking_error_m"],
        "std_error_m": m["std_tracking_error_m"],
        "max_error_m": m["max_tracking_error_m"],
        "max_vel_error_m_s": m["max_velocity_error_m_s"],
        "mean_f_hat_z_N": float(f_hat[ok_f, 2].mean()) if ok_f.any() else None,
        "mean_f_hat_N": float(np.linalg.norm(f_hat[ok_f], axis=1).mean()) if ok_f.any() else None,
        "mean_tau_hat_Nm": float(np.linalg.norm(tau_hat[ok_t], axis=1).mean()) if ok_t.any() else None,
        "mean_f_true_z_N": float(np.nanmean(f_true[:, 2])),
        "samples": int(m["tracked_samples"]),
    }




def _flight_config(spec: Mapping[str, Any], tunnel: Optional[str] = None):
    from ..fly import FlightConfig

    return FlightConfig(tunnel=tunnel, tunnel_file=spec.get("tunnel_file"), controller=spec["controller"], speed_policy=spec.get("speed_policy", "adaptive"),
                        v_fixed_m_s=spec.get("v_fixed_m_s"), seed=int(spec["seed"]),
                        realisation=spec.get("realisation", DEFAULT_REALISATION),
                        perception=spec.get("perception", DEFAULT_PERCEPTION), params=dict(spec.get("params", {})))


def _summary_metrics(s: Mapping[str, Any]) -> dict:
    keys = ("success", "collided", "reached_goal", "duration_s", "avg_speed_m_s", "max_speed_m_s", "avg_disturbance",
            "min_clearance_m", "tracking_rmse_m", "max_tracking_error_m", "max_velocity_error_m_s",
            "lateral_error_rms_m", "lateral_error_max_m", "vertical_error_rms_m", "vertical_error_max_m",
            "time_to_exit_s", "odometry_error_rms_m", "odometry_error_max_m", "degenerate_time_fraction",
            "deadline_misses", "v_max_mean_m_s", "v_max_min_m_s",
            "realtime_factor", "flight_time_s", "replans", "reason")
    return {k: s.get(k) for k in keys}


def run_tracking(spec: Mapping[str, Any]) -> dict:
    from ..fly import PERCEPTION, run_flight
    from ..tunnels import make_world

    traj, t0, t1 = tracking_trajectory(spec)
    cfg = _flight_config(spec)
    # Trajectory missions do not plan, so the map is unused: no operator-declared clear volume
    # (it would reach into the wall of the hover scene) and, with ideal perception, no LiDAR
    # (≈10× faster; the flight is bit-identical with and without it —
    # tests/python/test_experiments.py). Realistic perception keeps it: the LIO odometry is
    # computed from the scans, so the state estimate needs them.
    params = {"mission": {"initial_free_half_width_m": 0.0}}
    if PERCEPTION[cfg.perception].get("sim", {}).get("odometry_source") != "lio":
        params["sim"] = {"lidar_enabled": False}
    cfg.params = _merge(params, cfg.params)
    world = make_world(scene=SCENES[spec["experiment"]])
    start = time.perf_counter()
    res = run_flight(cfg, world=world, trajectory=traj, write_log=False)
    wall = time.perf_counter() - start
    tel = res.telemetry
    metrics = tracking_metrics(tel, t0, t1)
    metrics.update({"success": bool(res.summary["success"]), "collided": bool(res.summary["collided"]),
                    "reason": res.summary["reason"], "wall_s": wall,
                    "completed": bool(res.summary["reason"] == "trajectory complete"),
                    **{k: res.summary.get(k) for k in ("odometry_error_rms_m", "odometry_error_max_m",
                                                        "degenerate_time_fraction")}})
    out: dict = {"metrics": metrics}
    if spec.get("series"):
        t = tel["t_s"]
        keep = _downsample(t, SERIES_RATE_HZ)
        keep = keep[(t[keep] >= 0.0) & (t[keep] <= t1 + 0.5)]
        e = np.linalg.norm(tel["p_true"] - tel["p_ref"], axis=1)
        ev = np.linalg.norm(tel["v_true"] - tel["v_ref"], axis=1)
        out["series"] = {"t_s": _rows(t, keep), "p_true": _rows(tel["p_true"], keep), "p_ref": _rows(tel["p_ref"], keep),
                         "error_m": _rows(e, keep), "vel_error_m_s": _rows(ev, keep),
                         "f_hat_W": _rows(tel["f_hat_W"], keep), "tau_hat_B": _rows(tel["tau_hat_B"], keep),
                         "f_true_W": _rows(tel["f_true_W"], keep), "t0_s": t0, "t1_s": t1}
    return out


SERIES_KEYS = ("t_s", "p_true", "v_true", "p_est", "v_est", "p_ref", "tunnel_s_m", "v_max_m_s", "intensity",
               "peak_intensity", "f_hat_W", "tau_hat_B")


def flight_reference(tel: Mapping[str, np.ndarray]) -> dict:
    """The DAPCF flight's reference (p, v, a at the telemetry rate) from take-off to the end of
    the hover at the goal (landing left out), for the baseline controller."""
    from .._core import MissionPhase

    phase = tel["phase"].astype(int)
    end = len(phase)
    stops = np.nonzero(np.isin(phase, [int(MissionPhase.land), int(MissionPhase.landed), int(MissionPhase.aborted),
                                      int(MissionPhase.emergency)]))[0]
    if len(stops):
        end = int(stops[0])
    ok = np.isfinite(tel["p_ref"][:end, 0]) & np.isfinite(tel["v_ref"][:end, 0]) & np.isfinite(tel["a_ref"][:end, 0])
    idx = np.nonzero(ok)[0]
    q0 = tel["q_true"][0] if np.isfinite(tel["q_true"][0]).all() else np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = q0
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return {"t_s": tel["t_s"][idx].tolist(), "p": tel["p_ref"][idx].tolist(), "v": tel["v_ref"][idx].tolist(),
            "a": tel["a_ref"][idx].tolist(), "yaw_rad": yaw}


def run_tunnel(spec: Mapping[str, Any]) -> dict:
    from ..fly import run_flight

    cfg = _flight_config(spec, tunnel=spec["tunnel"])
    start = time.perf_counter()
    res = run_flight(cfg, write_log=False)
    wall = time.perf_counter() - start
    metrics = _summary_metrics(res.summary)
    metrics["wall_s"] = wall
    out: dict = {"metrics": metrics}
    tel = res.telemetry
    if spec.get("series"):
        keep = _downsample(tel["t_s"], SERIES_RATE_HZ)
        out["series"] = {k: _rows(tel[k], keep) for k in SERIES_KEYS}
    if spec.get("reference"):
        out["reference"] = flight_reference(tel)
    return out


def run_task(spec: Mapping[str, Any]) -> dict:
    """Fly one task; returns {"spec": spec without bulky inputs, "metrics": ..., ...}."""
    kind = spec["kind"]
    if kind == "tracking":
        out = run_tracking(spec)
    elif kind == "tunnel":
        out = run_tunnel(spec)
    elif kind == "se3":
        from .baseline import run_se3

        out = run_se3(spec)
    elif kind == "generated":
        from .suite import run_generated

        out = run_generated(spec)
    else:
        raise ValueError(f"kind: unknown task kind {kind!r}")
    out["spec"] = {k: v for k, v in spec.items() if k != "reference"}
    return out


def task_key(spec: Mapping[str, Any]) -> tuple:
    """Identity of a task (equal keys → identical results), for sharing flights between experiments."""
    return tuple(sorted((k, repr(v)) for k, v in spec.items() if k not in ("reference", "series")))
