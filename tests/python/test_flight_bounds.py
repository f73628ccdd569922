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

# Where the bounds come from (seeds 0-9, the native and the generic build, 60 flights):
#   failures   native none; generic two collisions (straight seed 0, curved seed 6, clearance
#              -0.001 and -0.003 m): a seed that grazes a wall on one CPU may touch it on another,
#              so a tunnel may lose one flight of its six and no more (at the measured rate, 2 in
#              60, two in six is about a 1-in-65 event per tunnel).
#   RMSE       set by the drawn plant, so it follows the seed across builds: generic/native per
#              seed 0.92-1.15 (straight), 0.92-1.19 (sloped), 0.91-1.05 (curved). A flight's
#              RMSE must stay within a factor 1.3 of its seed's native value (below).
#   the rest   follow the trajectory, which forks between builds: per-flight bands are the range
#              over both builds' successful flights widened (lateral maximum ×1.2, duration and
#              speed ×0.85 / ×1.15, clearance ×2/3, mean speed limit ×0.9 / ×1.1); the means over
#              the six seeds are the two builds' means widened (RMSE ±25 %, duration and speed
#              ±15 %, mean speed limit ±8 %, in-tunnel clearance ×0.75; the builds' means differed
#              by up to 19 %, 14 %, 13 % and 7 %, all in the straight tunnel).
RMSE_FACTOR = 1.3
RMSE_NATIVE_M = {  # native build, seeds 0-5 (the run above)
    "straight": (0.0415, 0.0388, 0.0172, 0.0174, 0.0254, 0.0141),
    "sloped": (0.0396, 0.0366, 0.0177, 0.0157, 0.0192, 0.0117),
    "curved": (0.0427, 0.0370, 0.0188, 0.0181, 0.0221, 0.0145),
}
# Per flight. Measured ranges (native ∪ generic, successful flights): straight lateral max
# ≤ 0.0835 m, duration 5.40-8.88 s, speed 0.435-0.677 m/s, clearance ≥ 0.0150 m, mean v_max
# 0.537-0.721 m/s; sloped ≤ 0.0680, 5.53-7.15, 0.539-0.667, ≥ 0.0211, 0.645-0.809; curved ≤ 0.0913,
# 5.50-9.48, 0.420-0.661, ≥ 0.0192, 0.524-0.714.
FLIGHT_BOUNDS = {
    "straight": dict(lateral_max_m=0.100, duration_s=(4.6, 10.2), speed_m_s=(0.37, 0.78), clearance_m=0.010,
                     v_max_mean_m_s=(0.48, 0.79)),
    "sloped": dict(lateral_max_m=0.082, duration_s=(4.7, 8.2), speed_m_s=(0.46, 0.77), clearance_m=0.014,
                   v_max_mean_m_s=(0.58, 0.89)),
    "curved": dict(lateral_max_m=0.110, duration_s=(4.7, 10.9), speed_m_s=(0.36, 0.76), clearance_m=0.013,
                   v_max_mean_m_s=(0.47, 0.785)),
}
# Means over seeds 0-5 (successful flights), native / generic: straight RMSE 0.0257 / 0.0216 m,
# duration 7.01 / 6.17 s, speed 0.532 / 0.599 m/s, mean v_max 0.637 / 0.680 m/s, clearance
# 0.0437 / 0.0556 m; sloped 0.0234 / 0.0241, 6.25 / 6.30, 0.592 / 0.605, 0.754 / 0.745,
# 0.0603 / 0.0511; curved 0.0256 / 0.0251, 6.97 / 6.46, 0.544 / 0.575, 0.652 / 0.661, 0.0424 / 0.0485.
MEAN_BOUNDS = {
    "straight": dict(rmse_m=(0.0162, 0.0321), duration_s=(5.24, 8.06), speed_m_s=(0.452, 0.689),
                     v_max_mean_m_s=(0.586, 0.735), clearance_m=0.033),
    "sloped": dict(rmse_m=(0.0176, 0.0301), duration_s=(5.31, 7.24), speed_m_s=(0.504, 0.696),
                   v_max_mean_m_s=(0.685, 0.814), clearance_m=0.038),
    "curved": dict(rmse_m=(0.0188, 0.0320), duration_s=(5.49, 8.01), speed_m_s=(0.462, 0.662),
                   v_max_mean_m_s=(0.599, 0.714), clearance_m=0.032),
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
    disturbance (measured mean 0.55-0.72 m/s on both builds against v_nom = 1.05 m/s). A risk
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
    policy in some seeds (seed 2: +0.08 s native, seed 5: -0.07 s generic). Paired means of
    adaptive minus fixed, seeds 0-5: +1.43 s native, +0.84 s generic (seeds 1-5)."""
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
