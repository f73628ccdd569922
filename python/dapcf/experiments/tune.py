"""python -m dapcf.experiments.tune — tune a baseline controller's gains, reproducibly.

Coordinate search over scale factors of the controller's gain groups (each group a gains vector
of configs/controllers' defaults, scaled as a whole so its axes keep their ratios):

  1. start from the C++ defaults (SE3: the fallback controller's gains; PID: PX4's 250 Racer);
  2. for each group in turn, fly every candidate scale of it with the others held, on the tuning
     tunnels and seeds; keep the best (objective below), then move to the next group;
  3. repeat for --passes passes (a pass changing nothing ends the search).

Objective, lexicographic: most successful flights, then the lowest mean tracking RMSE over all
the flights (a failed flight with its RMSE up to the failure), so a crashing gain never wins on
error and the search still moves while nothing succeeds. Ties keep the
incumbent. Tuning flies seeds from --seed (default 1000) on: disjoint from the evaluation seeds
of `python -m dapcf.experiments` (0 …), so the tuned gains are not fitted to the evaluation.
Every flight is lockstep and bit-reproducible, so the same command gives the same gains.

Writes configs/controllers/<controller>.yaml (or --out): the tuned ``params`` and, in its
header, the command, the tuning set, the objective of the winner and the git commit.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import yaml

from .. import config
from ..fly import controller_gains_file
from .runner import Runner

# Gain groups per controller: (group name, params path, field names scaled together).
GROUPS = {
    "se3-tuned": (("position", "se3", ("position_gain_1_s2",)),
                  ("velocity", "se3", ("velocity_gain_1_s",)),
                  ("attitude", "se3", ("attitude_gain_1_s", "pass_through_rate_gain_1_s"))),
    "pid-cascade": (("position", "pid", ("position_p_1_s",)),
                    ("velocity", "pid", ("velocity_p_1_s", "velocity_d")),
                    ("velocity_i", "pid", ("velocity_i_1_s2",)),
                    ("attitude", "pid", ("attitude_p_1_s",)),
                    ("rate", "pid", ("rate_p", "rate_i", "rate_d"))),
    "se3-integral": (("integral", "integrator", ("gain_1_s3",)),),
    "mdnmpc-integral": (("integral", "integrator", ("gain_1_s3",)),),
    # DAPCF's own MDNMPC: its one weight beyond Table II, the cross-track weight.
    "mdnmpc-indi": (("cross_track", "mpc.mpc", ("q_cross_track",)),),
}
# Starts other than the C++ default: the cross-track weight starts at Table II's horizontal
# weight (300 per m², the paper's cost), since its default 0 (off) cannot be scaled.
START = {"mdnmpc-indi": {"mpc": {"mpc": {"q_cross_track": 300.0}}}}
# se3-integral starts from se3-tuned's gains and tunes only its integrator.
BASE_OF = {"se3-integral": "se3-tuned"}
SCALES = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0)  # candidate factors per group (swept values)
DEFAULT_TUNNELS = ("straight", "sloped", "curved")
DEFAULT_SEED = 1000


def _defaults(controller: str) -> dict:
    """The starting params: the C++ defaults of the groups' structs, plus a base controller's file."""
    from .._core import FlightParams

    fp = config.to_dict(FlightParams())
    start = {}
    if controller in BASE_OF:
        from ..fly import controller_gains

        start = controller_gains(BASE_OF[controller])
    start = config.merge_nested(start, START.get(controller, {}))
    for _, struct, fields in GROUPS[controller]:
        node, defaults = _node(start, struct), _node(fp, struct)
        for f in fields:
            node.setdefault(f, defaults[f])
    return start


def _node(params: dict, struct: str) -> dict:
    """The mapping at a dotted struct path ('mpc.mpc'), created where missing."""
    for k in struct.split("."):
        params = params.setdefault(k, {})
    return params


def _scaled(params: Mapping, struct: str, fields: Sequence[str], factor: float) -> dict:
    out = json.loads(json.dumps(params))
    node = _node(out, struct)
    for f in fields:
        v = node[f]
        node[f] = [float(x) * factor for x in v] if isinstance(v, list) else float(v) * factor
    return out


def _specs(controller: str, params: Mapping, tunnels: Sequence[str], seeds: Sequence[int]) -> list:
    out = []
    for tn in tunnels:
        for sd in seeds:
            spec = {"kind": "tunnel", "controller": controller, "speed_policy": "adaptive", "seed": int(sd),
                    "params": json.loads(json.dumps(params))}
            if tn.endswith((".yaml", ".yml")):
                spec["tunnel_file"] = tn
                spec["tunnel"] = None
            else:
                spec["tunnel"] = tn
            out.append(spec)
    return out


def objective(results: Sequence[Mapping]) -> tuple:
    """(successes, mean tracking RMSE over every flight); more successes, then a smaller RMSE, is
    better. Failed flights count with their RMSE up to the failure, so the search still has a
    gradient while no candidate succeeds."""
    ms = [r["metrics"] for r in results]
    rmse = [m["tracking_rmse_m"] for m in ms if m.get("tracking_rmse_m") is not None]
    return sum(bool(m["success"]) for m in ms), (sum(rmse) / len(rmse)) if rmse else math.inf


def better(a: tuple, b: tuple) -> bool:
    return a[0] > b[0] or (a[0] == b[0] and a[1] < b[1] - 1e-9)


def tune(controller: str, runner, tunnels: Sequence[str], seeds: Sequence[int], passes: int = 2,
         scales: Sequence[float] = SCALES, log=print) -> tuple[dict, tuple, list]:
    best = _defaults(controller)
    best_obj = objective(runner.run(_specs(controller, best, tunnels, seeds), desc="start"))
    history = [{"group": "start", "scale": 1.0, "successes": best_obj[0], "rmse_m": best_obj[1]}]
    log(f"start: {best_obj[0]} successes, RMSE {best_obj[1]:.4f} m")
    for p in range(passes):
        changed = False
        for name, struct, fields in GROUPS[controller]:
            incumbent = best
            for s in scales:
                if s == 1.0:
                    continue
                cand = _scaled(incumbent, struct, fields, s)
                obj = objective(runner.run(_specs(controller, cand, tunnels, seeds), desc=f"{name}×{s}"))
                history.append({"pass": p, "group": name, "scale": s, "successes": obj[0], "rmse_m": obj[1]})
                log(f"pass {p} {name} ×{s}: {obj[0]} successes, RMSE {obj[1]:.4f} m")
                if better(obj, best_obj):
                    best, best_obj, changed = cand, obj, True
        if not changed:
            break
    return best, best_obj, history


def write_gains(path: Path, controller: str, params: Mapping, obj: tuple, tunnels, seeds, command: str,
                wall_s: float) -> None:
    from ..fly import git_commit

    what = ("DAPCF's MDNMPC, shared by every MDNMPC controller (docs/mdnmpc.md)" if controller == "mdnmpc-indi"
            else f"the {controller} baseline (docs/baselines.md, \"Baselines\")")
    head = [f"# Tuned gains of {what}. Produced by:",
            f"#   {command}",
            f"# on tunnels {', '.join(tunnels)}, seeds {min(seeds)}…{max(seeds)} (disjoint from the evaluation's",
            f"# seeds 0…), commit {git_commit()}, {wall_s / 60:.1f} min. Winner: {obj[0]} of "
            f"{len(tunnels) * len(seeds)} flights successful,",
            f"# mean tracking RMSE {obj[1]:.4f} m. fly --controller {controller} merges these under its own params."]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(head) + "\n" + yaml.safe_dump({"params": dict(params)}, sort_keys=True,
                                                            default_flow_style=None, width=100))


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.experiments.tune", description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", required=True, choices=sorted(GROUPS))
    ap.add_argument("--tunnels", default=",".join(DEFAULT_TUNNELS),
                    help="comma-separated paper tunnel names or tunnel YAML files (e.g. from `dapcf.world generate`)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"first tuning seed (default {DEFAULT_SEED})")
    ap.add_argument("--seeds", type=int, default=2, help="tuning seeds per tunnel (default 2)")
    ap.add_argument("--passes", type=int, default=2, help="coordinate-search passes (default 2)")
    ap.add_argument("--scales", default=",".join(str(s) for s in SCALES), help="candidate scale factors per group")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--out", metavar="FILE.yaml", help="default configs/controllers/<controller>.yaml")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object")
    a = ap.parse_args(argv)
    if a.seed < 1000:
        print("error: --seed: tuning seeds start at 1000 or above (the evaluation flies seeds 0…)", file=sys.stderr)
        return 2
    tunnels = [t for t in a.tunnels.split(",") if t]
    seeds = list(range(a.seed, a.seed + a.seeds))
    scales = [float(s) for s in a.scales.split(",") if s]
    command = "python -m dapcf.experiments.tune " + " ".join(shlex.quote(x) for x in (argv if argv is not None else sys.argv[1:]))
    start = time.perf_counter()
    log = (lambda *_: None) if a.json else (lambda m: print(m, file=sys.stderr))
    with Runner(workers=a.workers, progress=False) as runner:
        params, obj, history = tune(a.controller, runner, tunnels, seeds, a.passes, scales, log=log)
    wall = time.perf_counter() - start
    out = Path(a.out) if a.out else controller_gains_file(a.controller)
    write_gains(out, a.controller, params, obj, tunnels, seeds, command, wall)
    if a.json:
        print(json.dumps({"controller": a.controller, "params": params, "successes": obj[0], "rmse_m": obj[1],
                          "flights": len(tunnels) * len(seeds), "history": history, "file": str(out)}))
    else:
        print(f"{a.controller}: {obj[0]}/{len(tunnels) * len(seeds)} successful, RMSE {obj[1]:.4f} m → {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
