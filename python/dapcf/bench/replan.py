"""python -m dapcf.bench replan [--seeds 0,1,2] [--within 1.5,inf] [--noise] [--json]

The planner's replanning rule in the paper tunnels: for each partial-plan extension window
(`planner.extend_partial_within_s`), the replans and traverse durations of the default flight
per tunnel and seed. With --noise, the planner's run-to-run noise: the same seed flown under
two fixed limits that differ only in an irrelevant way (1.0 and 1.0 + 1e-6 m/s), whose
duration difference is the noise floor the policy effects must clear.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

TUNNELS = ("straight", "curved", "sloped")


def _floats(text: str) -> list:
    try:
        out = [float(x) for x in text.split(",") if x]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}") from None
    if not out or any(not (v > 0.0) for v in out):
        raise argparse.ArgumentTypeError(f"every value must be > 0 (inf allowed): {text!r}")
    return out


def _seeds(text: str) -> list:
    try:
        out = [int(x) for x in text.split(",") if x]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of integers: {text!r}") from None
    if not out or any(not (0 <= s < 2**63) for s in out):
        raise argparse.ArgumentTypeError(f"seeds must be in [0, 2^63): {text!r}")
    return out


def _fly(tunnel: str, seed: int, **kw) -> dict:
    from ..fly import FlightConfig, run_flight

    s = run_flight(FlightConfig(tunnel=tunnel, seed=seed, **kw), write_log=False).summary
    return {"success": bool(s["success"]), "duration_s": s["duration_s"], "replans": s["replans"],
            "max_speed_m_s": s["max_speed_m_s"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench replan", description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=_seeds, default=[0, 1, 2], help="seeds per tunnel (default 0,1,2)")
    ap.add_argument("--within", type=_floats, default=[1.5, math.inf],
                    help="extension windows to compare, s (default 1.5,inf)")
    ap.add_argument("--noise", action="store_true", help="also measure the run-to-run noise")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    out: dict = {"windows": {}, "noise": None}
    for w in a.within:
        key = "inf" if math.isinf(w) else f"{w:g}"
        out["windows"][key] = {tn: [dict(seed=sd, **_fly(tn, sd, params={"planner": {"extend_partial_within_s": w}}))
                                    for sd in a.seeds] for tn in TUNNELS}
    if a.noise:
        pairs = []
        for tn in TUNNELS:
            for sd in a.seeds:
                x = _fly(tn, sd, speed_policy="fixed", v_fixed_m_s=1.0)
                y = _fly(tn, sd, speed_policy="fixed", v_fixed_m_s=1.0 + 1e-6)
                d = (y["duration_s"] - x["duration_s"]) if x["success"] and y["success"] else None
                pairs.append({"tunnel": tn, "seed": sd, "duration_s": [x["duration_s"], y["duration_s"]],
                              "difference_s": d})
        diffs = [abs(p["difference_s"]) for p in pairs if p["difference_s"] is not None]
        out["noise"] = {"pairs": pairs, "max_abs_difference_s": max(diffs) if diffs else None,
                        "mean_abs_difference_s": sum(diffs) / len(diffs) if diffs else None}
    if a.json:
        print(json.dumps(out))
    else:
        for key, per in out["windows"].items():
            for tn, rows in per.items():
                print(f"within {key:>4s} s  {tn:9s} replans " + " / ".join(str(r["replans"]) for r in rows)
                      + "  duration " + " / ".join(f"{r['duration_s']:.2f}" if r["duration_s"] else "—" for r in rows)
                      + "  success " + " / ".join("yes" if r["success"] else "no" for r in rows))
        if out["noise"]:
            n = out["noise"]
            print(f"noise: |Δduration| mean {n['mean_abs_difference_s']} s, max {n['max_abs_difference_s']} s "
                  f"over {len(n['pairs'])} pairs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
