"""python -m dapcf.experiments noise [--trials N] [--seed S] [--speed V] [--epsilon E] [--json]

The planner's run-to-run noise beside the speed policy's effect. Every tunnel and seed flies
three times: a fixed speed limit V, the same limit V·(1 + E) (a change far below anything a
flight could mean: by default one part in a million), and the adaptive disturbance-aware limit.
The closed loop (map updates, replans, re-timings, the controller) turns that irrelevant change
into another flight, so the paired difference |d(V) − d(V·(1 + E))| of the two fixed flights is
how much a flight's duration moves for no reason; the paired difference d(adaptive) − d(V) is
the policy's effect. Both with 95 % bootstrap intervals over the seeds where the flights of the
pair succeeded, per tunnel, and their ratio.

Writes noise.csv (one row per flight) and noise.md under --out. Exit status: 0 done, 2 bad input.
"""
from __future__ import annotations

import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .batches import tunnel_spec
from .cli import PAPER_TUNNELS as TUNNELS
from .cli import UsageError, _Parser, check_seed_and_workers, fly_specs, out_dir, paper_tunnels, parse_sub
from .report import provenance, write_csv
from .stats import bootstrap_ci

DEFAULT_SPEED_M_S = 1.0
DEFAULT_EPSILON = 1e-6
DEFAULT_OUT = "runs/noise"
VARIANTS = ("fixed", "fixed-perturbed", "adaptive")


def noise_specs(tunnels: Sequence[str], trials: int, seed: int, speed: float, epsilon: float) -> list:
    specs = []
    for tunnel in tunnels:
        for i in range(trials):
            for variant in VARIANTS:
                spec = tunnel_spec(tunnel, seed + i, "adaptive" if variant == "adaptive" else f"fixed-{speed}")
                if variant == "fixed-perturbed":
                    spec["v_fixed_m_s"] = speed * (1.0 + epsilon)
                spec["variant"] = variant
                specs.append(spec)
    return specs


def _stats(xs: Sequence[float]) -> dict:
    return {"mean": float(np.mean(xs)) if xs else None, "ci95": bootstrap_ci(xs) if xs else None,
            "max": float(np.max(xs)) if xs else None, "n": len(xs)}


def _ok(m: Optional[Mapping[str, Any]]) -> bool:
    return bool(m and m["success"])


def _paired(flights: Mapping[int, Mapping[str, Mapping[str, Any]]], a: str, b: str, key: str) -> list:
    """metric(b) − metric(a) for every seed where both flights succeeded and report it."""
    out = []
    for m in flights.values():
        if _ok(m.get(a)) and _ok(m.get(b)) and m[a].get(key) is not None and m[b].get(key) is not None:
            out.append(float(m[b][key]) - float(m[a][key]))
    return out


def summarize_noise(results: Sequence[Mapping[str, Any]]) -> dict:
    """Per tunnel: the fixed pair's |Δduration| (noise), adaptive − fixed (effect), their ratio."""
    flights: dict = {}
    for r in results:
        flights.setdefault(r["spec"]["tunnel"], {}).setdefault(int(r["spec"]["seed"]), {})[r["spec"]["variant"]] = r["metrics"]
    out = {}
    for tunnel in sorted(flights, key=lambda t: TUNNELS.index(t) if t in TUNNELS else len(TUNNELS)):
        fl = flights[tunnel]
        n = _stats([abs(x) for x in _paired(fl, "fixed", "fixed-perturbed", "duration_s")])
        e = _stats(_paired(fl, "fixed", "adaptive", "duration_s"))
        ratio = (n["mean"] / abs(e["mean"])) if n["mean"] is not None and e["mean"] else None
        out[tunnel] = {"seeds": len(fl), "successes": {v: sum(_ok(m.get(v)) for m in fl.values()) for v in VARIANTS},
                       "noise_abs_duration_s": n, "effect_duration_s": e,
                       "effect_v_max_mean_m_s": _stats(_paired(fl, "fixed", "adaptive", "v_max_mean_m_s")),
                       "noise_over_effect": ratio,
                       # The claim the experiment tests: the noise's interval lies below the effect,
                       # and the effect's interval excludes zero.
                       "noise_below_effect": bool(n["ci95"] and e["ci95"] and n["ci95"][1] < abs(e["mean"])
                                                  and (e["ci95"][0] > 0 or e["ci95"][1] < 0))}
    return out


def _fmt(st: Mapping[str, Any], digits: int = 2) -> str:
    if st["mean"] is None:
        return "—"
    ci = st["ci95"]
    return f"{st['mean']:+.{digits}f} [{ci[0]:+.{digits}f}, {ci[1]:+.{digits}f}]" if ci else f"{st['mean']:+.{digits}f}"


def noise_markdown(summary: Mapping[str, Any]) -> str:
    meta = summary["meta"]
    lines = ["## Planner noise against the policy effect", "",
             f"`{meta['command']}` ({meta['flights']} flights, {meta['wall_s'] / 60:.1f} min; commit "
             f"`{meta.get('git_commit') or '?'}`, CPU {meta.get('cpu') or '?'}). Each tunnel and seed flies a fixed limit of {meta['speed_m_s']:g} m/s, "
             f"the same limit × (1 + {meta['epsilon']:g}), and the adaptive limit. Noise = |duration difference| of "
             "the two fixed flights of a seed; effect = adaptive − fixed duration of a seed; means with 95 % "
             "bootstrap intervals over the seeds where both flights of the pair succeeded.", "",
             "| tunnel | successes (fixed / perturbed / adaptive) | noise [s] | max noise [s] | effect [s] | "
             "v_max mean, adaptive − fixed [m/s] | noise / |effect| |",
             "|---|---|---|---|---|---|---|"]
    for tunnel, r in summary["tunnels"].items():
        s = r["successes"]
        nz = r["noise_abs_duration_s"]
        ratio = "—" if r["noise_over_effect"] is None else f"{r['noise_over_effect']:.2f}"
        mx = "—" if nz["max"] is None else f"{nz['max']:.2f}"
        lines.append(f"| {tunnel} | {s['fixed']} / {s['fixed-perturbed']} / {s['adaptive']} of {r['seeds']} | "
                     f"{_fmt(nz)} | {mx} | {_fmt(r['effect_duration_s'])} | {_fmt(r['effect_v_max_mean_m_s'], 3)} "
                     f"| {ratio} |")
    return "\n".join(lines) + "\n"


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = _Parser(prog="python -m dapcf.experiments noise", description=__doc__.split("\n\n")[1].replace("\n", " "))
    ap.add_argument("--trials", type=int, default=10, help="seeds per tunnel (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--tunnels", default=",".join(TUNNELS), help="comma-separated paper tunnels (default all three)")
    ap.add_argument("--speed", type=float, default=DEFAULT_SPEED_M_S, help="the fixed limit V, m/s (default 1.0)")
    ap.add_argument("--epsilon", type=float, default=DEFAULT_EPSILON,
                    help="relative change of the perturbed fixed limit (default 1e-6)")
    ap.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"writes noise.csv and noise.md (default {DEFAULT_OUT})")
    ap.add_argument("--json", action="store_true", help="print one JSON object with the results on stdout")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if not 1 <= a.trials <= 10000:
        raise UsageError(f"--trials: must be in [1, 10000], got {a.trials}")
    a.tunnels = paper_tunnels(a.tunnels)
    if not (math.isfinite(a.speed) and 0.1 <= a.speed <= 3.0):
        raise UsageError(f"--speed: must be in [0.1, 3] m/s, got {a.speed}")
    if not (math.isfinite(a.epsilon) and 0.0 < a.epsilon <= 0.01):
        raise UsageError(f"--epsilon: must be in (0, 0.01], got {a.epsilon}")
    check_seed_and_workers(a)
    out_dir(a.out)
    return a


def main(argv: Optional[list[str]] = None) -> int:
    from .cli import _jsonable

    argv = list(sys.argv[1:] if argv is None else argv)
    a = parse_sub(parse_args, argv, "dapcf.experiments noise")
    if a is None:
        return 2
    specs = noise_specs(a.tunnels, a.trials, a.seed, a.speed, a.epsilon)
    start = time.perf_counter()
    results = fly_specs(specs, a, "dapcf.experiments noise")
    if results is None:
        return 2
    summary = {"tunnels": summarize_noise(results),
               "meta": {"command": "python -m dapcf.experiments noise " + " ".join(shlex.quote(x) for x in argv),
                        "trials": a.trials, "seed": a.seed, "speed_m_s": a.speed, "epsilon": a.epsilon,
                        "flights": len(results), "wall_s": time.perf_counter() - start, **provenance()}}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "noise.csv", [{**r["spec"], **r["metrics"]} for r in results])
    (out / "noise.md").write_text(noise_markdown(summary))
    if a.json:
        print(json.dumps(_jsonable(summary)))
    else:
        print(noise_markdown(summary))
    return 0
