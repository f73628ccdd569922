"""python -m dapcf.bench {sim,observer,mpc,planner,loop,link,replan,trim,fuzz} [options]

Each benchmark lives in dapcf.bench.<name> with a main(argv) -> int.
"""
from __future__ import annotations

import importlib
import sys

BENCHMARKS = {
    "sim": "rigid-body simulator, optionally side by side with RotorPy (--vs rotorpy)",
    "observer": "dual-loop INDI observers and the inner loop: cost, delay, error",
    "mpc": "MDNMPC back ends in closed loop, optionally against acados (--vs acados)",
    "planner": "map update, front end, MINCO back end and replans in the paper tunnels",
    "loop": "the full flying system in lockstep: real-time factor and deadline misses",
    "link": "MAVLink command round trip over loopback",
    "replan": "the planner's replanning rule in the paper tunnels: replans, durations, run-to-run noise",
    "trim": "the IMU's phantom force and the lateral error in the paper tunnels, with and without the level trim",
    "fuzz": "malformed tunnel, vehicle, mission files and fly arguments: tracebacks, hangs, message sizes",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        for name, text in BENCHMARKS.items():
            print(f"  {name:9s} {text}")
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in BENCHMARKS:
        print(f"dapcf.bench: unknown benchmark '{name}' (choose from {', '.join(BENCHMARKS)})", file=sys.stderr)
        return 2
    try:
        module = importlib.import_module(f"dapcf.bench.{name}")
    except ModuleNotFoundError as e:
        print(f"dapcf.bench: benchmark '{name}' is not available in this build ({e})", file=sys.stderr)
        return 2
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
