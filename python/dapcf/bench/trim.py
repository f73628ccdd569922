"""python -m dapcf.bench trim [--seeds 0,1,2,3] [--realisation typical] [--trim 1.0] [--json]

What the IMU's errors do to the force estimate and the lateral tracking in the paper tunnels,
with neither, with the take-off's level trim (`mission.level_trim_s`) and with the in-flight
accelerometer correction (`observer_accel_correction`): per tunnel and seed, the
phantom horizontal force |mean(f̂_xy − f_xy)| over the traverse (what the observer reports beyond
the forces the simulator applied), the largest and RMS lateral error, the smallest in-tunnel
clearance and the traverse duration; and their means over the flights.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .replan import TUNNELS, _seeds

TRAVERSE = 2  # MissionPhase.traverse


def traverse_figures(res) -> dict:
    """A flight's phantom force during the traverse and its summary's lateral and clearance figures."""
    t = res.telemetry
    m = (np.asarray(t["phase"]) == TRAVERSE) & np.isfinite(t["f_hat_W"][:, 0]) & np.isfinite(t["f_true_W"][:, 0])
    phantom = (float(np.linalg.norm(np.mean(t["f_hat_W"][m, :2] - t["f_true_W"][m, :2], axis=0)))
               if m.any() else None)
    s = res.summary
    return {"success": bool(s["success"]), "phantom_force_N": phantom, "lateral_error_max_m": s["lateral_error_max_m"],
            "lateral_error_rms_m": s["lateral_error_rms_m"], "min_clearance_m": s["min_clearance_m"],
            "duration_s": s["duration_s"]}


def _mean(rows: list, key: str):
    v = [r[key] for r in rows if r[key] is not None]
    return float(np.mean(v)) if v else None


def main(argv: list[str] | None = None) -> int:
    from ..fly import FlightConfig, run_flight
    from ..realisations import DEFAULT_REALISATION

    ap = argparse.ArgumentParser(prog="python -m dapcf.bench trim", description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=_seeds, default=[0, 1, 2, 3], help="seeds per tunnel (default 0,1,2,3)")
    ap.add_argument("--realisation", default=DEFAULT_REALISATION, help=f"plant profile (default {DEFAULT_REALISATION})")
    ap.add_argument("--trim", type=float, default=1.0, help="mission.level_trim_s of the trimmed flights (default 1.0)")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    out: dict = {"realisation": a.realisation, "trim_s": a.trim, "variants": {}}
    variants = (("off", {}), ("trim", {"mission": {"level_trim_s": a.trim}}),
                ("accel_correction", {"observer_accel_correction": True}))
    for name, params in variants:
        rows = []
        for tn in TUNNELS:
            for seed in a.seeds:
                cfg = FlightConfig(tunnel=tn, seed=seed, realisation=a.realisation, params=params)
                rows.append({"tunnel": tn, "seed": seed, **traverse_figures(run_flight(cfg, write_log=False))})
        clear = [r["min_clearance_m"] for r in rows if r["min_clearance_m"] is not None]
        out["variants"][name] = {"flights": rows, "successes": sum(r["success"] for r in rows),
                                 **{f"mean_{k}": _mean(rows, k) for k in ("phantom_force_N", "lateral_error_max_m",
                                                                          "lateral_error_rms_m", "min_clearance_m",
                                                                          "duration_s")},
                                 "smallest_clearance_m": min(clear, default=None)}
    if a.json:
        print(json.dumps(out))
        return 0
    for name, v in out["variants"].items():
        print(f"{name}: {v['successes']}/{len(v['flights'])} succeeded; phantom force {v['mean_phantom_force_N']:.3f} N, "
              f"lateral max {v['mean_lateral_error_max_m']:.3f} m, lateral RMS {v['mean_lateral_error_rms_m']:.3f} m, "
              f"in-tunnel clearance mean {v['mean_min_clearance_m']:.3f} m (smallest {v['smallest_clearance_m']:.3f} m), "
              f"duration {v['mean_duration_s']:.2f} s", file=sys.stdout)
    return 0
