"""python -m dapcf.bench observer [--seed N] [--no-tunnel] [--no-indi] [--repeats N] [--json]

Runs the standard observer profile in C++ (dapcf._core.run_observer_profile): hover with
free-air calibration, 1 N force steps and 0.02 N·m torque steps on each axis, force and torque
ramps, then hover on the centre line of a 0.6 × 0.6 m tunnel with the near-wall aerodynamics
(recirculation turbulence). Scores the dual-loop observers against the simulator's true
disturbance and times both observers plus the inner INDI loop per 500 Hz step on the recorded
sensor stream (fastest of --repeats replays). Target: step_ns <= 1000.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

TARGET_STEP_NS = 1000.0


def _args(argv):
    p = argparse.ArgumentParser(prog="python -m dapcf.bench observer", description=__doc__.split("\n\n")[1])
    p.add_argument("--seed", type=int, default=1, help="simulator and sensor seed (default 1)")
    p.add_argument("--no-tunnel", action="store_true", help="skip the tunnel-turbulence segment")
    p.add_argument("--no-indi", action="store_true", help="hold the vehicle with the harness PD law instead of INDI")
    p.add_argument("--repeats", type=int, default=20, help="timing replays, fastest kept (default 20)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p.parse_args(argv)


def run(seed: int = 1, tunnel: bool = True, indi: bool = True, repeats: int = 20) -> dict:
    from .. import _core

    params = _core.ObserverProfileParams()
    params.seed = seed
    params.include_tunnel = tunnel
    params.use_indi = indi
    params.timing_repeats = repeats
    params.validate()
    r = _core.run_observer_profile(_core.VehicleParams(), params)

    def val(x):
        return None if x is None or (isinstance(x, float) and math.isnan(x)) else x

    return {
        "step_ns": val(r.step_ns),
        "force_rms_error_N": val(r.force_rms_error_N),
        "torque_rms_error_Nm": val(r.torque_rms_error_Nm),
        "force_delay_s": val(r.force_delay_s),
        "torque_delay_s": val(r.torque_delay_s),
        "observer_step_ns": val(r.observer_step_ns),
        "indi_step_ns": val(r.indi_step_ns),
        "force_rms_error_delay_comp_N": val(r.force_rms_error_delay_comp_N),
        "tunnel_force_rms_error_N": val(r.tunnel_force_rms_error_N),
        "tunnel_mean_intensity": val(r.tunnel_mean_intensity),
        "steps": r.steps,
        "simulated_s": r.duration_s,
        "target_step_ns": TARGET_STEP_NS,
        "meets_target": bool(r.step_ns <= TARGET_STEP_NS),
    }


def main(argv: list[str] | None = None) -> int:
    a = _args(list(sys.argv[1:] if argv is None else argv))
    if a.repeats < 1:
        print("dapcf.bench observer: --repeats must be >= 1", file=sys.stderr)
        return 2
    try:
        res = run(a.seed, not a.no_tunnel, not a.no_indi, a.repeats)
    except Exception as e:  # ConfigError or a missing build: one line, non-zero exit
        print(f"dapcf.bench observer: {e}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(res))
    else:
        print(f"per-step cost (observers + INDI): {res['step_ns']:.0f} ns  (observers {res['observer_step_ns']:.0f} ns, "
              f"INDI {res['indi_step_ns']:.0f} ns; target <= {TARGET_STEP_NS:.0f} ns)")
        print(f"force RMS error  {res['force_rms_error_N']:.3f} N   (steps/ramps at the best lag: "
              f"{res['force_rms_error_delay_comp_N']:.3f} N), delay {1e3 * res['force_delay_s']:.0f} ms")
        print(f"torque RMS error {res['torque_rms_error_Nm']:.4f} N·m, delay {1e3 * res['torque_delay_s']:.0f} ms")
        if res["tunnel_force_rms_error_N"] is not None:
            print(f"tunnel segment: force RMS error {res['tunnel_force_rms_error_N']:.3f} N, "
                  f"mean intensity {res['tunnel_mean_intensity']:.2f}")
    return 0 if res["meets_target"] else 1


if __name__ == "__main__":
    sys.exit(main())
