"""python -m dapcf.experiments sweep --set PATH=V1,V2,... [--set ...] [--tunnels T,...] [--trials N] [--json]

A parameter sweep of the default system in the paper tunnels: every combination of the values
given to the FlightParams fields named by --set (dotted paths, e.g. sim.aero.buffet_lateral)
flies every tunnel with seeds S … S + N − 1, and per combination and tunnel it reports the
successes (95 % Wilson interval), the collisions, and the means (95 % bootstrap intervals) of
the largest lateral tracking error, the smallest in-tunnel clearance and the duration over the
flights that succeeded. For the parameters that have no source (docs/aerodynamics.md marks them):
how much the results depend on them.

Writes sweep.csv (one row per flight) and sweep.md under --out. Exit status: 0 done, 2 bad input.
"""
from __future__ import annotations

import itertools
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .._core import ConfigError
from ..limits import shown
from .batches import tunnel_spec
from .cli import UsageError, _Parser, check_seed_and_workers, fly_specs, out_dir, paper_tunnels, parse_sub
from .report import provenance, write_csv
from .stats import bootstrap_ci, wilson_ci

DEFAULT_OUT = "runs/sweep"
MAX_COMBINATIONS = 64
METRICS = (("lateral_error_max_m", "largest lateral error [m]"), ("min_clearance_m", "smallest clearance [m]"),
           ("duration_s", "duration [s]"))


def parse_set(text: str) -> tuple:
    """'a.b.c=1,2.5' → ('a.b.c', [1.0, 2.5]); numbers or true/false."""
    path, eq, values = text.partition("=")
    if not eq or not path.strip() or not values.strip():
        raise UsageError(f"--set: expected PATH=V1,V2,..., got {shown(text)}")
    keys = path.strip().split(".")
    if any(not k.isidentifier() for k in keys):
        raise UsageError(f"--set: {shown(path)} is not a dotted field path")
    out = []
    for v in values.split(","):
        v = v.strip()
        if v.lower() in ("true", "false"):
            out.append(v.lower() == "true")
            continue
        try:
            x = float(v)
        except ValueError:
            raise UsageError(f"--set {shown(path)}: {shown(v)} is not a number or true/false") from None
        if not math.isfinite(x):
            raise UsageError(f"--set {shown(path)}: values must be finite, got {shown(v)}")
        out.append(x)
    return path.strip(), out


def combination_params(combo: Mapping[str, Any]) -> dict:
    """{'a.b': 1, 'a.c': 2} → {'a': {'b': 1, 'c': 2}}; a path inside another's value is refused."""
    params: dict = {}
    for path, value in combo.items():
        *parents, leaf = path.split(".")
        cur = params
        for k in parents:
            cur = cur.setdefault(k, {})
            if not isinstance(cur, dict):
                raise UsageError(f"--set: {shown(path)} lies inside another --set's value")
        if isinstance(cur.get(leaf), dict):
            raise UsageError(f"--set: {shown(path)} holds other --set fields")
        cur[leaf] = value
    return params


def check_params(params: Mapping[str, Any]) -> None:
    """Unknown fields and out-of-bounds values fail here, before any flight."""
    from .. import config
    from .._core import FlightParams

    config.build(FlightParams, params, path="params")


def sweep_specs(sets: Sequence[tuple], tunnels: Sequence[str], trials: int, seed: int) -> list:
    specs = []
    for values in itertools.product(*[v for _, v in sets]):
        combo = {p: v for (p, _), v in zip(sets, values)}
        params = combination_params(combo)
        for tunnel in tunnels:
            for i in range(trials):
                spec = tunnel_spec(tunnel, seed + i)
                spec["params"] = params
                spec["combination"] = json.dumps(combo, sort_keys=True)
                specs.append(spec)
    return specs


def _mean_ci(xs: Sequence[float]) -> dict:
    v = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return {"mean": float(np.mean(v)) if v else None, "ci95": bootstrap_ci(v)}


def summarize_sweep(results: Sequence[Mapping[str, Any]]) -> list:
    """One row per combination and tunnel, in the order flown."""
    groups: dict = {}
    for r in results:
        groups.setdefault((r["spec"]["combination"], r["spec"]["tunnel"]), []).append(r["metrics"])
    rows = []
    for (combo, tunnel), ms in groups.items():
        ok = [m for m in ms if m["success"]]
        row = {"combination": json.loads(combo), "tunnel": tunnel, "flights": len(ms), "successes": len(ok),
               "success_ci95": wilson_ci(len(ok), len(ms)), "collisions": sum(bool(m["collided"]) for m in ms)}
        for key, _ in METRICS:
            row[key] = _mean_ci([m[key] for m in ok])
        rows.append(row)
    return rows


def sweep_markdown(rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    lines = ["## Parameter sweep", "",
             f"`{meta['command']}` ({meta['flights']} flights, {meta['wall_s'] / 60:.1f} min; commit "
             f"`{meta.get('git_commit') or '?'}`). Means with 95 % bootstrap intervals over the flights that "
             "succeeded; successes with a 95 % Wilson interval.", "",
             "| " + " | ".join([*meta["paths"], "tunnel", "successes", "collisions", *[t for _, t in METRICS]]) + " |",
             "|" + "---|" * (len(meta["paths"]) + 3 + len(METRICS))]
    for r in rows:
        ci = r["success_ci95"]
        cells = [f"{r['combination'][p]:g}" if not isinstance(r["combination"][p], bool) else str(r["combination"][p])
                 for p in meta["paths"]]
        cells += [r["tunnel"], f"{r['successes']}/{r['flights']} [{100 * ci[0]:.0f}–{100 * ci[1]:.0f} %]",
                  str(r["collisions"])]
        for key, _ in METRICS:
            m = r[key]
            cells.append("—" if m["mean"] is None else
                         f"{m['mean']:.3f} [{m['ci95'][0]:.3f}, {m['ci95'][1]:.3f}]")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def parse_args(argv: list[str]):
    ap = _Parser(prog="python -m dapcf.experiments sweep", description=__doc__.split("\n\n")[1].replace("\n", " "))
    ap.add_argument("--set", action="append", default=[], metavar="PATH=V1,V2,...",
                    help="a FlightParams field (dotted path) and its values; repeat for a grid")
    ap.add_argument("--tunnels", default="straight", help="comma-separated paper tunnels (default straight)")
    ap.add_argument("--trials", type=int, default=6, help="seeds per tunnel and combination (default 6)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"writes sweep.csv and sweep.md (default {DEFAULT_OUT})")
    ap.add_argument("--json", action="store_true", help="print one JSON object with the results on stdout")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if not a.set:
        raise UsageError("--set: give at least one PATH=V1,V2,...")
    a.sets = [parse_set(s) for s in a.set]
    paths = [p for p, _ in a.sets]
    if len(set(paths)) != len(paths):
        raise UsageError("--set: each field once")
    n = math.prod(len(v) for _, v in a.sets)
    if n > MAX_COMBINATIONS:
        raise UsageError(f"--set: {n} combinations, at most {MAX_COMBINATIONS}")
    for values in itertools.product(*[v for _, v in a.sets]):
        try:
            check_params(combination_params({p: v for p, v in zip(paths, values)}))
        except ConfigError as e:
            raise UsageError(f"--set: {e}") from None
    a.tunnels = paper_tunnels(a.tunnels)
    if not 1 <= a.trials <= 1000:
        raise UsageError(f"--trials: must be in [1, 1000], got {a.trials}")
    check_seed_and_workers(a)
    out_dir(a.out)
    return a


def main(argv: Optional[list[str]] = None) -> int:
    from .cli import _jsonable

    argv = list(sys.argv[1:] if argv is None else argv)
    a = parse_sub(parse_args, argv, "dapcf.experiments sweep")
    if a is None:
        return 2
    specs = sweep_specs(a.sets, a.tunnels, a.trials, a.seed)
    start = time.perf_counter()
    results = fly_specs(specs, a, "dapcf.experiments sweep")
    if results is None:
        return 2
    rows = summarize_sweep(results)
    meta = {"command": "python -m dapcf.experiments sweep " + " ".join(shlex.quote(x) for x in argv),
            "paths": [p for p, _ in a.sets], "tunnels": a.tunnels, "trials": a.trials, "seed": a.seed,
            "flights": len(results), "wall_s": time.perf_counter() - start, **provenance()}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "sweep.csv", [{**{k: v for k, v in r["spec"].items() if k != "params"}, **r["metrics"]}
                                  for r in results])
    md = sweep_markdown(rows, meta)
    (out / "sweep.md").write_text(md)
    if a.json:
        print(json.dumps(_jsonable({"rows": rows, "meta": meta})))
    else:
        print(md)
    return 0
