"""Flight-level bounds: the three paper tunnels flown in lockstep for fixed seeds, every flight's
tracking error, duration, speed, speed limit and in-tunnel clearance inside bands measured from
this stack, the means over the seeds inside narrower bands, and the risk function's effect
against a fixed limit at v_nom.

Why two kinds of band. The same build and seed fly bit-identically, but the core is built with
-march=native, so another x86 CPU rounds differently and the same seed flies a different flight
(its drawn plant is the same, its trajectory is not). The per-flight bands are the range
measured over ten seeds on two builds, widened; they catch gross faults (an observer that
doubles the tracking error, a lost clearance). The means over the seeds move less between CPUs
and catch a fault that shifts every flight a little (a risk function fed the instantaneous
intensity instead of its window peak: a mean speed limit 16-30 % higher, flights 9-26 %
shorter). Changing a controller, the planner or the world on purpose moves these numbers:
re-measure and restate the bounds with the values they came from.

Measured with this file run as a script, on this stack's native build and on a generic one
(-DDAPCF_NATIVE_ARCH=OFF: no FMA, every flight takes another rounding path, our stand-in for
another CPU):

    PYTHONPATH=python python tests/python/test_flight_bounds.py --seeds 0-9
    PYTHONPATH=python DAPCF_CORE_DIR=<generic build>/python_module python tests/python/test_flight_bounds.py --seeds 0-9

and, for the risk-function tests, both again with `--tunnels straight --policy fixed`.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys

import pytest

from dapcf.fly import FlightConfig, run_flight

pytestmark = pytest.mark.flight

# Every choice that selects a component is stated, so a later change of a default moves no
# bound silently.
CONFIG = dict(perception="ideal", realisation="typical", controller="mdnmpc-indi", solver="rti",
              vehicle="dapcf-250", realtime=False)
TUNNELS = ("straight", "sloped", "curved")
SEEDS = (0, 1, 2, 3, 4, 5)
FIGURES = ("tracking_rmse_m", "lateral_error_max_m", "duration_s", "avg_speed_m_s", "min_clearance_m",
           "v_max_mean_m_s")

# Where the bounds come from (seeds 0-9, the native and the generic build, 60 flights, at commit
# 63d4abc: the MDNMPC's cross-track weight, configs/controllers/mdnmpc-indi.yaml):
#   failures   none on either build (before the cross-track weight the generic build touched
#              twice in 60): a seed that grazes a wall on one CPU may touch it on another, so a
#              tunnel may lose one flight of its six and no more.
#   RMSE       set by the drawn plant, so it follows the seed across builds: generic/native per
#              seed 0.81-1.07 (straight), 0.88-1.05 (sloped), 0.93-1.15 (curved). A flight's
#              RMSE must stay within a factor 1.3 of its seed's native value (below).
#   the rest   follow the trajectory, which forks between builds: per-flight bands are the range
#              over both builds' successful flights widened (lateral maximum ×1.2, duration and
#              speed ×0.85 / ×1.15, clearance ×2/3, mean speed limit ×0.9 / ×1.1); the means over
#              the six seeds are the two builds' means widened (RMSE ±25 %, duration and speed
#              ±15 %, mean speed limit ±8 %, in-tunnel clearance ×0.75; the builds' means differed
#              by up to 2 % (RMSE), 5 % (duration), 3 % (speed), 2 % (speed limit) and 25 % (clearance,
#              sloped).
RMSE_FACTOR = 1.3
RMSE_NATIVE_M = {  # native build, seeds 0-5 (the run above)
    "straight": (0.0316, 0.0336, 0.0151, 0.0143, 0.0176, 0.0145),
    "sloped": (0.0271, 0.0336, 0.0141, 0.0134, 0.0162, 0.0106),
    "curved": (0.0298, 0.0319, 0.0136, 0.0145, 0.0177, 0.0137),
}
# Per flight. Measured ranges (native ∪ generic, successful flights): straight lateral max
# ≤ 0.0607 m, duration 5.43-10.15 s, speed 0.384-0.672 m/s, clearance ≥ 0.0325 m, mean v_max
# 0.495-0.716 m/s; sloped ≤ 0.0434, 5.63-7.27, 0.504-0.672, ≥ 0.0461, 0.659-0.819; curved ≤ 0.0561,
# 5.37-8.17, 0.459-0.677, ≥ 0.0182, 0.564-0.730.
FLIGHT_BOUNDS = {
    "straight": dict(lateral_max_m=0.073, duration_s=(4.6, 11.7), speed_m_s=(0.33, 0.77), clearance_m=0.022,
                     v_max_mean_m_s=(0.45, 0.79)),
    "sloped": dict(lateral_max_m=0.052, duration_s=(4.8, 8.4), speed_m_s=(0.43, 0.77), clearance_m=0.031,
                   v_max_mean_m_s=(0.59, 0.90)),
    "curved": dict(lateral_max_m=0.067, duration_s=(4.6, 9.4), speed_m_s=(0.39, 0.78), clearance_m=0.012,
                   v_max_mean_m_s=(0.51, 0.80)),
}
# Means over seeds 0-5 (successful flights), native / generic: straight RMSE 0.0211 / 0.0207 m,
# duration 7.21 / 6.86 s, speed 0.531 / 0.548 m/s, mean v_max 0.638 / 0.653 m/s, clearance
# 0.0571 / 0.0591 m; sloped 0.0192 / 0.0191, 6.30 / 6.25, 0.589 / 0.603, 0.742 / 0.747,
# 0.0701 / 0.0561; curved 0.0202 / 0.0206, 6.50 / 6.55, 0.569 / 0.567, 0.659 / 0.661, 0.0573 / 0.0549.
MEAN_BOUNDS = {
    "straight": dict(rmse_m=(0.0155, 0.0264), duration_s=(5.83, 8.29), speed_m_s=(0.451, 0.630),
                     v_max_mean_m_s=(0.587, 0.705), clearance_m=0.043),
    "sloped": dict(rmse_m=(0.0143, 0.0240), duration_s=(5.31, 7.25), speed_m_s=(0.501, 0.693),
                   v_max_mean_m_s=(0.682, 0.807), clearance_m=0.042),
    "curved": dict(rmse_m=(0.0151, 0.0257), duration_s=(5.53, 7.54), speed_m_s=(0.482, 0.654),
                   v_max_mean_m_s=(0.607, 0.714), clearance_m=0.041),
}

_flights: dict = {}


def config(tunnel: str, seed: int, policy: str = "adaptive", v_fixed_m_s: float | None = None) -> FlightConfig:
    return FlightConfig(tunnel=tunnel, seed=seed, speed_policy=policy, v_fixed_m_s=v_fixed_m_s, **CONFIG)


def flight(tunnel: str, seed: int, policy: str = "adaptive", v_fixed_m_s: float | None = None) -> dict:
    """The summary of one lockstep flight, flown once per session."""
    key = (tunnel, seed, policy, v_fixed_m_s)
    if key not in _flights:
        _flights[key] = run_flight(config(tunnel, seed, policy, v_fixed_m_s), write_log=False).summary
    return _flights[key]


def v_nom_m_s() -> float:
    return config("straight", 0).flight_params().speed.v_nom_m_s


def measure(seeds, policy: str = "adaptive", tunnels=TUNNELS, out=sys.stdout) -> None:
    """Each flight's figures (one JSON line) and each tunnel's range and mean over the seeds."""
    for tunnel in tunnels:
        rows = []
        for seed in seeds:
            s = flight(tunnel, seed, policy, v_nom_m_s() if policy == "fixed" else None)
            rows.append(s)
            print(json.dumps({"tunnel": tunnel, "seed": seed, "success": s["success"], "collided": s["collided"],
                              **{k: s[k] for k in FIGURES}}), file=out, flush=True)
        for k in FIGURES:
            v = [r[k] for r in rows if r["success"]]  # a failed flight is counted, not measured
            first = [r[k] for r in rows[:len(SEEDS)] if r["success"]]
            if v and first:
                print(f"# {tunnel} {k}: min {min(v):.4f} max {max(v):.4f} mean {statistics.mean(v):.4f} "
                      f"mean(first {len(SEEDS)} seeds) {statistics.mean(first):.4f}", file=out, flush=True)


def within(x, lo_hi) -> bool:
    return lo_hi[0] <= x <= lo_hi[1]


def successful(tunnel: str) -> list[dict]:
    return [s for s in (flight(tunnel, seed) for seed in SEEDS) if s["success"]]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("tunnel", TUNNELS)
def test_flight_stays_inside_its_bands(tunnel, seed):
    """One lockstep flight: tracking error (against its seed), lateral error, duration, speed,
    speed limit and the exact in-tunnel clearance. A failed flight is counted by
    test_a_tunnel_loses_at_most_one_flight instead."""
    s = flight(tunnel, seed)
    if not s["success"]:
        pytest.skip(f"{tunnel} seed {seed} failed ({s['reason']}): counted by the tunnel's failure test")
    b = FLIGHT_BOUNDS[tunnel]
    ref = RMSE_NATIVE_M[tunnel][SEEDS.index(seed)]
    assert ref / RMSE_FACTOR <= s["tracking_rmse_m"] <= ref * RMSE_FACTOR, ("tracking_rmse_m", s["tracking_rmse_m"], ref)
    assert s["lateral_error_max_m"] <= b["lateral_max_m"], ("lateral_error_max_m", s["lateral_error_max_m"])
    assert within(s["duration_s"], b["duration_s"]), ("duration_s", s["duration_s"])
    assert within(s["avg_speed_m_s"], b["speed_m_s"]), ("avg_speed_m_s", s["avg_speed_m_s"])
    assert within(s["v_max_mean_m_s"], b["v_max_mean_m_s"]), ("v_max_mean_m_s", s["v_max_mean_m_s"])
    # exact narrow phase, inside the tunnel only
    assert s["min_clearance_m"] >= b["clearance_m"], ("min_clearance_m", s["min_clearance_m"])


@pytest.mark.parametrize("tunnel", TUNNELS)
def test_a_tunnel_loses_at_most_one_flight(tunnel):
    failed = [(seed, flight(tunnel, seed)["reason"]) for seed in SEEDS if not flight(tunnel, seed)["success"]]
    assert len(failed) <= 1, failed


@pytest.mark.parametrize("tunnel", TUNNELS)
def test_tunnel_means_stay_inside_their_bands(tunnel):
    """The means over the seeds: steadier across CPUs than one flight, so their bands are narrow
    enough for a fault that moves every flight a little (a faster speed limit, a weaker observer)."""
    ok = successful(tunnel)
    b = MEAN_BOUNDS[tunnel]
    mean = {k: statistics.mean(s[k] for s in ok) for k in FIGURES}
    outside = {k: (mean[k], b[band]) for k, band in (("tracking_rmse_m", "rmse_m"), ("duration_s", "duration_s"),
                                                     ("avg_speed_m_s", "speed_m_s"), ("v_max_mean_m_s", "v_max_mean_m_s"))
               if not within(mean[k], b[band])}
    if mean["min_clearance_m"] < b["clearance_m"]:
        outside["min_clearance_m"] = (mean["min_clearance_m"], b["clearance_m"])
    assert not outside, outside  # figure: (mean, band)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_risk_function_lowers_the_speed_limit(seed):
    """Straight tunnel, same seed, adaptive against a fixed limit at v_nom: the fixed flight's
    limit is v_nom throughout, the adaptive one's falls well below it in the tunnel's
    disturbance (measured mean 0.50-0.72 m/s on both builds against v_nom = 1.05 m/s). A risk
    function that is disconnected (intensity 0) or never binds fails this."""
    v_nom = v_nom_m_s()
    fixed = flight("straight", seed, "fixed", v_nom)
    assert fixed["v_max_min_m_s"] == pytest.approx(v_nom) and fixed["v_max_mean_m_s"] == pytest.approx(v_nom)
    adaptive = flight("straight", seed)
    assert adaptive["v_max_mean_m_s"] < v_nom - 0.25
    assert adaptive["v_max_min_m_s"] < adaptive["v_max_mean_m_s"] <= v_nom


def test_the_risk_function_slows_the_straight_tunnel_flights():
    """Over the seeds both policies finish, the adaptive flights take longer than the fixed ones
    at v_nom. One seed is not enough: the planner's own noise moves a flight by as much as the
    policy in some seeds (seed 4: +0.22 s native, seed 5: -0.02 s generic). Paired means of
    adaptive minus fixed, seeds 0-5: +1.42 s native, +1.04 s generic."""
    v_nom = v_nom_m_s()
    pairs = [(flight("straight", seed), flight("straight", seed, "fixed", v_nom)) for seed in SEEDS]
    pairs = [(a["duration_s"], f["duration_s"]) for a, f in pairs if a["success"] and f["success"]]
    assert len(pairs) >= len(SEEDS) - 1
    assert statistics.mean(a - f for a, f in pairs) > 0.25, pairs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-9", help="first-last")
    ap.add_argument("--policy", choices=("adaptive", "fixed"), default="adaptive", help="fixed: at v_nom")
    ap.add_argument("--tunnels", default=",".join(TUNNELS))
    a = ap.parse_args()
    first, last = (int(x) for x in a.seeds.split("-"))
    measure(range(first, last + 1), a.policy, a.tunnels.split(","))
