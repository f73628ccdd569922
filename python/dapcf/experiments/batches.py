"""The paper's experiments (§IV) as task batches and their aggregation.

Each experiment turns (trials, seed) into task dicts (trial i flies with seed S + i) and its
results into the experiments' JSON object, per-flight CSV rows and the aggregate tables of the
report. ``ablation``'s SE3 baseline is a second stage: it flies the reference of the adaptive
DAPCF flight of the same tunnel and seed.
"""
from __future__ import annotations

import json
import math
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from .stats import bootstrap_ci, wilson_ci

HOVER_HEIGHTS_M = (0.2, 0.6, 1.0)
HOVER_DURATION_S = 12.0
CONTROLLERS = ("mdnmpc", "mdnmpc-indi")
TUNNELS = ("straight", "sloped", "curved")
FIXED_SPEEDS_M_S = (0.3, 0.6, 1.0, 1.5, 2.0)
# Baseline controllers (fly --controller), each flying the adaptive policy on the state estimate
# like DAPCF; "no-indi" is the paper's MDNMPC baseline, "se3-baseline" RotorPy's SE3 on the true
# state replaying the adaptive flight's reference (the earlier baseline, kept as context).
BASELINE_CONTROLLERS = ("mdnmpc-integral", "se3-tuned", "se3-integral", "pid-cascade")
# Variants of DAPCF's own flight: "paper-weights" flies the MDNMPC with Table II's world-frame
# position weight (no cross-track weight, docs/mdnmpc.md).
VARIANTS = {"paper-weights": {"mpc": {"mpc": {"q_cross_track": 0.0}}}}
POLICIES = (("adaptive",) + tuple(f"fixed-{v}" for v in FIXED_SPEEDS_M_S) + tuple(VARIANTS) + ("no-indi",) +
            BASELINE_CONTROLLERS + ("se3-baseline",))
EXPERIMENTS = ("hover", "circle", "lemniscate", "tunnels", "ablation")
FIGURE_TUNNEL = "sloped"


def _key(controller: str) -> str:
    return controller.replace("-", "_")


def _mean(xs) -> Optional[float]:
    v = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return float(np.mean(v)) if v else None


def _std(xs) -> Optional[float]:
    v = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return float(np.std(v)) if len(v) > 1 else (0.0 if v else None)


# --- task lists --------------------------------------------------------------------------------

def hover_specs(trials: int, seed: int, hover_s: float = HOVER_DURATION_S) -> list:
    return [{"kind": "tracking", "experiment": "hover", "height_m": h, "duration_s": float(hover_s),
             "controller": c, "seed": seed + i, "series": i == 0}
            for h in HOVER_HEIGHTS_M for c in CONTROLLERS for i in range(trials)]


def tracking_specs(experiment: str) -> Callable[[int, int], list]:
    def specs(trials: int, seed: int) -> list:
        return [{"kind": "tracking", "experiment": experiment, "controller": c, "seed": seed + i, "series": i == 0}
                for c in CONTROLLERS for i in range(trials)]
    return specs


def tunnel_spec(tunnel: str, seed: int, policy: str = "adaptive") -> dict:
    spec = {"kind": "tunnel", "tunnel": tunnel, "controller": "mdnmpc-indi", "speed_policy": "adaptive",
            "seed": seed}
    if policy.startswith("fixed-"):
        spec["speed_policy"] = "fixed"
        spec["v_fixed_m_s"] = float(policy.split("-", 1)[1])
    elif policy == "no-indi":
        spec["controller"] = "mdnmpc"
    elif policy in VARIANTS:
        spec["variant"] = policy
        spec["params"] = json.loads(json.dumps(VARIANTS[policy]))
    elif policy in BASELINE_CONTROLLERS:
        spec["controller"] = policy
    elif policy != "adaptive":
        raise ValueError(f"policy: not a DAPCF flight policy: {policy!r}")
    return spec


def tunnels_specs(trials: int, seed: int) -> list:
    out = []
    for tn in TUNNELS:
        for i in range(trials):
            s = tunnel_spec(tn, seed + i)
            s["series"] = tn == FIGURE_TUNNEL and i == 0
            out.append(s)
    return out


def ablation_specs(trials: int, seed: int) -> list:
    out = []
    for tn in TUNNELS:
        for i in range(trials):
            for pol in POLICIES[:-1]:
                s = tunnel_spec(tn, seed + i, pol)
                if pol == "adaptive":
                    s["reference"] = True
                out.append(s)
    return out


def ablation_stage2(specs: Sequence[Mapping], results: Sequence[Mapping]) -> list:
    """SE3 tasks: one per adaptive DAPCF flight, on that flight's reference."""
    out = []
    for s, r in zip(specs, results):
        if s.get("reference") and s["controller"] == "mdnmpc-indi" and s["speed_policy"] == "adaptive":
            se3 = {"kind": "se3", "tunnel": s["tunnel"], "seed": s["seed"], "reference": r["reference"]}
            # The plant is the DAPCF flight's; the perception only labels the row (SE3 flies the
            # true state, but its reference is the one flown with that perception).
            for k in ("realisation", "perception"):
                if k in s:
                    se3[k] = s[k]
            out.append(se3)
    return out


SPECS = {"hover": hover_specs, "circle": tracking_specs("circle"), "lemniscate": tracking_specs("lemniscate"),
         "tunnels": tunnels_specs, "ablation": ablation_specs}
STAGE2 = {"ablation": ablation_stage2}


def policy_of(spec: Mapping) -> str:
    if spec["kind"] == "se3":
        return "se3-baseline"
    if spec.get("variant") in VARIANTS:
        return spec["variant"]
    if spec["controller"] == "mdnmpc":
        return "no-indi"
    if spec["controller"] in BASELINE_CONTROLLERS:
        return spec["controller"]
    if spec["speed_policy"] == "fixed":
        return f"fixed-{spec['v_fixed_m_s']}"
    return "adaptive"


def controller_of_policy(policy: str) -> str:
    """The controller a row of the ablation flies."""
    if policy == "no-indi":
        return "mdnmpc"
    if policy in BASELINE_CONTROLLERS:
        return policy
    if policy == "se3-baseline":
        return "se3-rotorpy-truth"
    return "mdnmpc-indi"


# --- aggregation -------------------------------------------------------------------------------

def _flat_row(r: Mapping) -> dict:
    row = {k: v for k, v in r["spec"].items() if k not in ("series", "reference", "kind", "params")}
    row.update({k: v for k, v in r["metrics"].items()})
    return row


def summarize_hover(results: Sequence[Mapping]) -> dict:
    table = []
    js = {}
    for h in HOVER_HEIGHTS_M:
        per = {}
        for c in CONTROLLERS:
            rs = [r["metrics"] for r in results if r["spec"]["height_m"] == h and r["spec"]["controller"] == c]
            # Crashed or unfinished hovers are failures, counted beside the means, not in them:
            # an error over the few samples before a crash says nothing about holding a hover.
            ok = [m for m in rs if m["completed"] and not m["collided"]]
            per[c] = {"mean_error_m": _mean(m["mean_error_m"] for m in ok),
                      "mean_error_ci95": bootstrap_ci(m["mean_error_m"] for m in ok),
                      "std_error_m": _mean(m["std_error_m"] for m in ok),
                      "max_error_m": _mean(m["max_error_m"] for m in ok),
                      "f_hat_z_N": _mean(m["mean_f_hat_z_N"] for m in ok),
                      "tau_hat_Nm": _mean(m["mean_tau_hat_Nm"] for m in ok),
                      "f_true_z_N": _mean(m["mean_f_true_z_N"] for m in ok),
                      "completed": sum(bool(m["completed"]) for m in rs),
                      "collided": sum(bool(m["collided"]) for m in rs), "trials": len(rs),
                      "held": len(ok), "success_ci95": wilson_ci(len(ok), len(rs))}
            table.append({"height_m": h, "controller": c, **per[c]})
        js[f"{h:.1f}"] = {"mdnmpc_error_m": per["mdnmpc"]["mean_error_m"],
                          "mdnmpc_error_ci95": per["mdnmpc"]["mean_error_ci95"],
                          "mdnmpc_failures": per["mdnmpc"]["trials"] - per["mdnmpc"]["held"],
                          "indi_error_m": per["mdnmpc-indi"]["mean_error_m"],
                          "indi_error_ci95": per["mdnmpc-indi"]["mean_error_ci95"],
                          "indi_failures": per["mdnmpc-indi"]["trials"] - per["mdnmpc-indi"]["held"],
                          "force_z_N": per["mdnmpc-indi"]["f_hat_z_N"]}
    return {"json": js, "table": table}


def summarize_tracking(results: Sequence[Mapping]) -> dict:
    js, table = {}, []
    for c in CONTROLLERS:
        rs = [r["metrics"] for r in results if r["spec"]["controller"] == c]
        ok = [m for m in rs if m["completed"] and not m.get("collided")]  # failures: counted, not averaged
        agg = {"rmse_m": _mean(m["rmse_m"] for m in ok), "rmse_ci95": bootstrap_ci(m["rmse_m"] for m in ok),
               "max_error_m": _mean(m["max_error_m"] for m in ok),
               "max_vel_error_m_s": _mean(m["max_vel_error_m_s"] for m in ok),
               "max_vel_error_ci95": bootstrap_ci(m["max_vel_error_m_s"] for m in ok),
               "failures": len(rs) - len(ok)}
        js[_key(c)] = agg
        table.append({"controller": c, **agg, "rmse_std_m": _std(m["rmse_m"] for m in ok),
                      "f_hat_N": _mean(m["mean_f_hat_N"] for m in ok),
                      "completed": sum(bool(m["completed"]) for m in rs), "trials": len(rs)})
    return {"json": js, "table": table}


def _reason(text: str) -> str:
    """A failure reason without its coordinates (for the tables)."""
    return text.split(" at (")[0].split(": ")[0] if text else ""


def _success_stats(rs: Sequence[Mapping]) -> dict:
    ok = [m for m in rs if m["success"]]
    n = len(rs)
    collisions = sum(bool(m["collided"]) for m in rs)
    clear = [m["min_clearance_m"] for m in rs if m.get("min_clearance_m") is not None]
    return {"success_rate": (len(ok) / n) if n else None, "success_ci95": wilson_ci(len(ok), n),
            "collision_rate": (collisions / n) if n else None, "collision_ci95": wilson_ci(collisions, n),
            "duration_s": _mean(m["duration_s"] for m in ok),
            "duration_ci95": bootstrap_ci(m["duration_s"] for m in ok),
            "avg_speed_m_s": _mean(m["avg_speed_m_s"] for m in ok),
            "avg_speed_ci95": bootstrap_ci(m["avg_speed_m_s"] for m in ok),
            "max_speed_m_s": _mean(m["max_speed_m_s"] for m in ok),
            # the error split (across the direction of travel / vertical), the largest of each flight
            "lateral_error_max_m": _mean(m.get("lateral_error_max_m") for m in ok),
            "lateral_error_max_ci95": bootstrap_ci(m.get("lateral_error_max_m") for m in ok),
            "vertical_error_max_m": _mean(m.get("vertical_error_max_m") for m in ok),
            "vertical_error_max_ci95": bootstrap_ci(m.get("vertical_error_max_m") for m in ok),
            "time_to_exit_s": _mean(m.get("time_to_exit_s") for m in ok),
            "time_to_exit_ci95": bootstrap_ci(m.get("time_to_exit_s") for m in ok),
            # exact clearance inside the tunnel (the summary's min_clearance_m), over every flight
            "min_clearance_in_tunnel_m": min(clear, default=None),
            **_odometry_stats(rs),
            "trials": n, "successes": len(ok)}


ODOMETRY_KEYS = ("odometry_error_rms_m", "odometry_error_max_m", "degenerate_time_fraction")
ODOMETRY_JSON_KEYS = ("odometry_error_rms_m", "odometry_error_rms_ci95", "odometry_error_max_m",
                      "odometry_error_max_ci95", "degenerate_time_fraction", "degenerate_time_fraction_ci95")


def _odometry_stats(rs: Sequence[Mapping]) -> dict:
    """The state estimate's quality (odometry error against the truth, the share of the flight
    the estimator was degenerate), mean [95 % CI] over every flight: a flight that failed because
    its odometry drifted is exactly the one the perception comparison is about."""
    out = {}
    for k, ci in zip(ODOMETRY_KEYS, ODOMETRY_JSON_KEYS[1::2]):
        out[k] = _mean(m.get(k) for m in rs)
        out[ci] = bootstrap_ci(m.get(k) for m in rs)
    return out


def summarize_tunnels(results: Sequence[Mapping]) -> dict:
    js, table = {}, []
    for tn in TUNNELS:
        rs = [r["metrics"] for r in results if r["spec"]["tunnel"] == tn]
        st = _success_stats(rs)
        ok = [m for m in rs if m["success"]]
        st["avg_disturbance"] = _mean(m["avg_disturbance"] for m in ok)
        st["avg_disturbance_ci95"] = bootstrap_ci(m["avg_disturbance"] for m in ok)
        st["min_clearance_m"] = st["min_clearance_in_tunnel_m"]
        js[tn] = {k: st[k] for k in ("success_rate", "success_ci95", "avg_disturbance", "avg_disturbance_ci95",
                                     "avg_speed_m_s", "avg_speed_ci95", "max_speed_m_s", "duration_s",
                                     "duration_ci95", "min_clearance_in_tunnel_m", "lateral_error_max_m",
                                     "lateral_error_max_ci95", "vertical_error_max_m", "vertical_error_max_ci95",
                                     "time_to_exit_s", "time_to_exit_ci95", "trials") + ODOMETRY_JSON_KEYS}
        reasons = sorted({_reason(m["reason"]) for m in rs if not m["success"]})
        table.append({"tunnel": tn, **st, "failures": "; ".join(reasons)})
    return {"json": js, "table": table}


def summarize_ablation(results: Sequence[Mapping]) -> dict:
    js, table = {}, []
    for tn in TUNNELS:
        js[tn] = {}
        for pol in POLICIES:
            rs = [r["metrics"] for r in results if r["spec"]["tunnel"] == tn and policy_of(r["spec"]) == pol]
            st = _success_stats(rs)
            st["controller"] = controller_of_policy(pol)
            st["tracking_rmse_m"] = _mean(m.get("tracking_rmse_m") for m in rs if m["success"])
            st["max_tracking_error_m"] = _mean(m.get("max_tracking_error_m") for m in rs if m["success"])
            js[tn][pol] = {k: st[k] for k in ("controller", "success_rate", "success_ci95", "collision_rate",
                                              "collision_ci95", "duration_s", "duration_ci95",
                                              "min_clearance_in_tunnel_m", "tracking_rmse_m", "lateral_error_max_m",
                                              "vertical_error_max_m", "time_to_exit_s", "trials")
                             + ODOMETRY_JSON_KEYS}
            reasons = sorted({_reason(m["reason"]) for m in rs if not m["success"]})
            table.append({"tunnel": tn, "policy": pol, **st, "failures": "; ".join(reasons)})
    return {"json": js, "table": table}


SUMMARIZE = {"hover": summarize_hover, "circle": summarize_tracking, "lemniscate": summarize_tracking,
             "tunnels": summarize_tunnels, "ablation": summarize_ablation}


def rows(results: Sequence[Mapping]) -> list:
    return [_flat_row(r) for r in results]
