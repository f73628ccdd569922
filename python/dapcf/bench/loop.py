"""python -m dapcf.bench loop [--json] [--tunnels T,...] [--seeds S,...] [--perception P,...] [--cpu N] [--no-log]

The full flying system in lockstep: each flight of the default mission (adaptive
speed, MDNMPC + INDI, RTI back end at 100 Hz, every loop at its rate) in each tunnel and seed
and with each perception setting (by default both, ideal and realistic, one after the other for
each tunnel and seed so that the machine's load falls on both alike), with its MCAP log written to
a scratch file as `python -m dapcf.fly --log` does, every thread pinned to one core (--cpu;
Linux). Reports per flight the real-time factor (simulated over wall time of the same flight),
deadline misses, and each loop's CPU time (the sum of its steps' thread CPU times); then per
perception setting the minimum and median factor, and the realistic setting's wall time per
flight over the ideal one's (a ratio of flights measured side by side). Target: >= 10x real
time on one core with 0 deadline misses.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

TARGET_REALTIME_FACTOR = 10.0
TUNNELS = ("straight", "sloped", "curved")


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def fly_once(tunnel: str, seed: int, log_dir: Path | None, perception: str = "ideal") -> dict:
    """One lockstep flight; its summary figures and per-loop CPU time (ms)."""
    from ..fly import FlightConfig, run_flight

    log = str(log_dir / f"{tunnel}-{seed}-{perception}.mcap") if log_dir else None
    res = run_flight(FlightConfig(tunnel=tunnel, seed=seed, log=log, perception=perception), write_log=log is not None)
    s = res.summary
    return {
        "tunnel": tunnel, "seed": seed, "perception": perception, "success": bool(s["success"]),
        "realtime_factor": float(s["realtime_factor"]), "deadline_misses": int(s["deadline_misses"]),
        "flight_time_s": float(s["flight_time_s"]),
        "loop_cpu_ms": {name: l["steps"] * l["mean_latency_ms"] for name, l in s["loops"].items()},
    }


def _factors(flights: list[dict]) -> dict:
    rtf = [f["realtime_factor"] for f in flights]
    return {"min_realtime_factor": min(rtf), "median_realtime_factor": statistics.median(rtf),
            "deadline_misses": sum(f["deadline_misses"] for f in flights),
            "all_succeeded": all(f["success"] for f in flights)}


def run(tunnels: list[str], seeds: list[int], cpu: int | None, write_log: bool,
        perceptions: tuple[str, ...] = ("ideal",)) -> dict:
    if cpu is not None:
        # Threads inherit the affinity: the executor's loops start after this.
        os.sched_setaffinity(0, {cpu})
    flights = []
    with tempfile.TemporaryDirectory(prefix="dapcf-bench-loop-") as tmp:
        for tunnel in tunnels:
            for seed in seeds:
                for perception in perceptions:
                    flights.append(fly_once(tunnel, seed, Path(tmp) if write_log else None, perception))
    res = {"cpu": cpu, "log": write_log, "flights": flights, **_factors(flights),
           "target_realtime_factor": TARGET_REALTIME_FACTOR,
           "perception": {p: _factors([f for f in flights if f["perception"] == p]) for p in perceptions}}
    if {"ideal", "realistic"} <= set(perceptions):
        # Wall time per simulated second, realistic over ideal, flight by flight (same tunnel and seed).
        by = {(f["tunnel"], f["seed"], f["perception"]): f for f in flights}
        ratios = [by[(t, s, "ideal")]["realtime_factor"] / by[(t, s, "realistic")]["realtime_factor"]
                  for t in tunnels for s in seeds]
        res["realistic_over_ideal_wall_time"] = {"median": statistics.median(ratios), "min": min(ratios),
                                                 "max": max(ratios)}
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench loop", description=__doc__.splitlines()[2])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--tunnels", default=",".join(TUNNELS), help="comma-separated presets")
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    ap.add_argument("--perception", default="ideal,realistic",
                    help="comma-separated perception settings of dapcf.fly (default both, side by side)")
    ap.add_argument("--cpu", type=int, default=0, help="core to pin every thread to (-1: no pinning)")
    ap.add_argument("--no-log", action="store_true", help="do not write the flights' MCAP logs")
    args = ap.parse_args(argv)
    tunnels = [t for t in args.tunnels.split(",") if t]
    bad = [t for t in tunnels if t not in TUNNELS]
    try:
        seeds = _ints(args.seeds)
    except ValueError:
        seeds = []
    from ..fly import PERCEPTION

    perceptions = tuple(dict.fromkeys(p for p in args.perception.split(",") if p))
    if not perceptions or any(p not in PERCEPTION for p in perceptions):
        print(f"dapcf.bench loop: --perception must name settings ({', '.join(PERCEPTION)}), got {args.perception!r}",
              file=sys.stderr)
        return 2
    if bad or not tunnels or not seeds:
        print(f"dapcf.bench loop: --tunnels must name presets ({', '.join(TUNNELS)}) and --seeds integers",
              file=sys.stderr)
        return 2
    cpu = None if args.cpu < 0 else args.cpu
    if cpu is not None and (not hasattr(os, "sched_setaffinity") or cpu not in os.sched_getaffinity(0)):
        print(f"dapcf.bench loop: --cpu {cpu} is not available to this process (use -1 for no pinning)",
              file=sys.stderr)
        return 2
    res = run(tunnels, seeds, cpu, not args.no_log, perceptions)
    if args.json:
        print(json.dumps(res))
        return 0
    where = f"pinned to core {cpu}" if cpu is not None else "not pinned"
    print(f"lockstep flights, {where}, log {'written' if res['log'] else 'not written'}")
    for f in res["flights"]:
        loops = "  ".join(f"{k} {v:.0f}" for k, v in sorted(f["loop_cpu_ms"].items(), key=lambda kv: -kv[1])[:5])
        print(f"  {f['tunnel']:8s} seed {f['seed']} {f['perception']:9s}: {f['realtime_factor']:5.1f}x  "
              f"misses {f['deadline_misses']}  {'ok' if f['success'] else 'FAILED'}  | loop CPU ms over "
              f"{f['flight_time_s']:.1f} s: {loops}")
    for p, r in res["perception"].items():
        print(f"  {p}: real-time factor min {r['min_realtime_factor']:.1f}x, median {r['median_realtime_factor']:.1f}x "
              f"(target >= {TARGET_REALTIME_FACTOR:.0f}x), deadline misses {r['deadline_misses']}")
    if "realistic_over_ideal_wall_time" in res:
        q = res["realistic_over_ideal_wall_time"]
        print(f"  realistic over ideal, wall time per flight: median {q['median']:.2f}x "
              f"[{q['min']:.2f}, {q['max']:.2f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
