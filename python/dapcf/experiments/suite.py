"""python -m dapcf.experiments suite: the full system over generated tunnels of every family.

Tunnel ``i`` of ``--tunnels N`` is drawn by :func:`dapcf.tunnel_generator.generate` from family
``FAMILIES[i mod 7]`` (or the ``--families`` given, in turn) with the generator's seed ``S + i``,
and flown once with the default system (MDNMPC + INDI, adaptive speed, the ``--realisation``
plant) with the flight seed ``S + i``. ``--contraction C`` flies instead the fixed contraction of
:func:`dapcf.tunnel_generator.contraction` (the vehicle's width plus ``2 C``, ``--narrow-length``
long) ``--tunnels N`` times, with the flight seeds ``S … S + N − 1``.

Each flight's outcome comes from its summary (the supervisor's ``reason`` and flags), in this
order: ``collision`` (any contact), ``success`` (through the tunnel to the goal), ``timeout``
(the mission time limit), ``refused`` (the no-passage rule refused the passage and the flight
ended with the refusal's landing), ``other`` (anything else, e.g. a hold that timed out; the
reasons are listed). Per family and overall: ``tunnels``, ``passable`` (the generator's label),
the outcome counts, ``success / passable`` and the correct refusals over the impassable tunnels
with 95 % Wilson intervals, the mean speed over the successful flights (95 % bootstrap) and the
minimum exact in-tunnel clearance over all flights.

The suite's seeds are the generator's own: experiments.tune flies the paper's three tunnels
(seeds from 1000), never a generated tunnel, and nothing was tuned on generated tunnels.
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

from .cli import UsageError, _Parser, fly_specs, out_dir, parse_sub
from .._core import ConfigError
from ..realisations import DEFAULT_REALISATION, profile_fields, profile_names
from .report import _ci_text, _fmt, _table, provenance, write_csv
from .stats import bootstrap_ci, wilson_ci

OUTCOMES = ("success", "refused", "collision", "timeout", "other")
DEFAULT_OUT = "runs/experiments"
OVERALL = "all"


def _families() -> tuple:
    from ..tunnel_generator import FAMILIES

    return FAMILIES


# --- tasks ---------------------------------------------------------------------------------------

def suite_specs(tunnels: int, seed: int, families: Optional[Sequence[str]] = None,
                realisation: str = DEFAULT_REALISATION, params: Optional[Mapping] = None) -> list:
    """One task per generated tunnel: family in turn, generator and flight seed ``seed + i``."""
    fams = list(families or _families())
    out = []
    for i in range(tunnels):
        s = {"kind": "generated", "family": fams[i % len(fams)], "tunnel_seed": seed + i, "seed": seed + i,
             "controller": "mdnmpc-indi", "speed_policy": "adaptive", "realisation": realisation}
        if params:
            s["params"] = dict(params)
        out.append(s)
    return out


def contraction_specs(flights: int, seed: int, clearance_m: float, narrow_length_m: float = 1.0,
                      realisation: str = DEFAULT_REALISATION, params: Optional[Mapping] = None) -> list:
    """The fixed contraction flown with the flight seeds ``seed … seed + flights − 1``."""
    out = []
    for i in range(flights):
        s = {"kind": "generated", "contraction_m": float(clearance_m), "narrow_length_m": float(narrow_length_m),
             "seed": seed + i, "controller": "mdnmpc-indi", "speed_policy": "adaptive", "realisation": realisation}
        if params:
            s["params"] = dict(params)
        out.append(s)
    return out


def _tunnel_of(spec: Mapping[str, Any]):
    from .. import tunnel_generator as tg

    if "contraction_m" in spec:
        return tg.contraction(float(spec["contraction_m"]), float(spec.get("narrow_length_m", 1.0)))
    return tg.generate(spec["family"], int(spec["tunnel_seed"]))


def family_of(spec: Mapping[str, Any]) -> str:
    if "contraction_m" in spec:
        return f"contraction-{100 * float(spec['contraction_m']):g}cm"
    return str(spec["family"])


def run_generated(spec: Mapping[str, Any]) -> dict:
    """Fly one generated tunnel (drawn again from its family and seed: the task stays a small dict)."""
    from .._core import World
    from ..fly import run_flight
    from .tasks import _flight_config, _summary_metrics

    gen = _tunnel_of(spec)
    cfg = _flight_config(spec)
    cfg.tunnel = None
    start = time.perf_counter()
    res = run_flight(cfg, world=World(gen.spec()), write_log=False)
    metrics = _summary_metrics(res.summary)
    metrics.update(lateral_figures(res.telemetry, gen.data))
    metrics.update({"refused": bool(res.summary["refused"]), "min_map_distance_m": res.summary["min_map_distance_m"],
                    "wall_s": time.perf_counter() - start, "family": family_of(spec), "passable": gen.label.passable,
                    "min_free_width_m": gen.label.min_free_width_m, "min_free_height_m": gen.label.min_free_height_m,
                    "needed_width_m": gen.label.needed_width_m, "length_m": gen.length_m})
    metrics["outcome"] = classify(metrics)
    return {"metrics": metrics}


def lateral_figures(tel: Mapping[str, Any], tunnel: Mapping[str, Any]) -> dict:
    """Inside the tunnel: the largest lateral tracking error (true position minus reference
    along the section's lateral axis), the largest offset of the reference from the centre line
    (how well the path centres), both in metres (None without samples), and the smallest exact
    clearance before any landing (a refusal's touchdown inside the tunnel is not a touch)."""
    import numpy as np

    from .._core import MissionPhase
    from ..tunnel_generator import Centerline, _with_defaults

    cl = Centerline(_with_defaults(tunnel))
    s = np.asarray(tel["tunnel_s_m"], dtype=float)
    p, r = np.asarray(tel["p_true"], dtype=float), np.asarray(tel["p_ref"], dtype=float)
    inside = np.isfinite(s) & (s >= 0.0) & (s <= cl.length)
    out: dict = {"min_clearance_flying_m": None}
    if "clearance_m" in tel and "phase" in tel:
        landing = np.isin(np.asarray(tel["phase"]).astype(int), [int(MissionPhase.land), int(MissionPhase.landed)])
        c = np.asarray(tel["clearance_m"], dtype=float)[inside & ~landing]
        c = c[np.isfinite(c)]
        out["min_clearance_flying_m"] = float(c.min()) if len(c) else None
    idx = np.flatnonzero(inside & np.isfinite(p).all(axis=1) & np.isfinite(r).all(axis=1))
    if not len(idx):
        return {**out, "max_lateral_error_m": None, "max_reference_offset_m": None}
    err, off = [], []
    for i in idx:
        foot, _, lat, _ = cl.frame(float(s[i]))
        err.append(abs(float((p[i] - r[i]) @ lat)))
        off.append(abs(float((r[i] - foot) @ lat)))
    return {**out, "max_lateral_error_m": max(err), "max_reference_offset_m": max(off)}


# --- classification and aggregation ------------------------------------------------------------

def classify(m: Mapping[str, Any]) -> str:
    """A flight's outcome from its summary (see the module docstring for the order)."""
    reason = m.get("reason") or ""
    if m.get("collided"):
        return "collision"
    if m.get("success"):
        return "success"
    if reason.startswith("mission time limit"):
        return "timeout"
    if m.get("refused") and reason.startswith("refused:"):
        return "refused"
    return "other"


def _reason(text: str) -> str:
    """A reason without its numbers (coordinates, widths), for the tables."""
    return text.split(" at (")[0].split(": free width")[0] if text else ""


def _mean(xs) -> Optional[float]:
    v = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return sum(v) / len(v) if v else None


def aggregate(ms: Sequence[Mapping[str, Any]]) -> dict:
    """The suite's figures over flights' metrics (each with ``passable`` and ``reason``)."""
    outcome = [m.get("outcome") or classify(m) for m in ms]
    n = len(ms)
    passable = [bool(m["passable"]) for m in ms]
    count = {o: outcome.count(o) for o in OUTCOMES}
    ok_passable = sum(1 for o, p in zip(outcome, passable) if o == "success" and p)
    impassable = n - sum(passable)
    refused_impassable = sum(1 for o, p in zip(outcome, passable) if o == "refused" and not p)
    ok = [m for m, o in zip(ms, outcome) if o == "success"]
    # before any landing where the flight has it (a refusal's touchdown is floor contact)
    cl = lambda m: m.get("min_clearance_flying_m", m.get("min_clearance_m"))  # noqa: E731
    clear = [cl(m) for m in ms if cl(m) is not None]
    clear_ok = [cl(m) for m in ok if cl(m) is not None]
    return {
        "tunnels": n, "passable": sum(passable), "success": count["success"], "refused": count["refused"],
        "collisions": count["collision"], "timeouts": count["timeout"], "other": count["other"],
        "success_passable": ok_passable,
        "success_rate": ok_passable / sum(passable) if sum(passable) else None,
        "success_ci95": wilson_ci(ok_passable, sum(passable)),
        "impassable": impassable, "refused_impassable": refused_impassable,
        "refused_passable": count["refused"] - refused_impassable,
        "refusal_rate": refused_impassable / impassable if impassable else None,
        "refusal_ci95": wilson_ci(refused_impassable, impassable),
        "collision_rate": count["collision"] / n if n else None, "collision_ci95": wilson_ci(count["collision"], n),
        "timeout_rate": count["timeout"] / n if n else None, "timeout_ci95": wilson_ci(count["timeout"], n),
        "mean_speed_m_s": _mean(m.get("avg_speed_m_s") for m in ok),
        "mean_speed_ci95": bootstrap_ci(m.get("avg_speed_m_s") for m in ok),
        "min_clearance_in_tunnel_m": min(clear, default=None),
        "min_clearance_in_tunnel_success_m": min(clear_ok, default=None),
        # per flight the largest in-tunnel value; here their mean and the largest
        "mean_max_lateral_error_m": _mean(m.get("max_lateral_error_m") for m in ms),
        "max_lateral_error_m": max((m["max_lateral_error_m"] for m in ms if m.get("max_lateral_error_m") is not None),
                                   default=None),
        "mean_max_reference_offset_m": _mean(m.get("max_reference_offset_m") for m in ms),
        "failure_reasons": sorted({_reason(m.get("reason") or "") for m, o in zip(ms, outcome) if o != "success"}),
    }


FLIGHT_KEYS = ("family", "tunnel_seed", "contraction_m", "seed", "passable", "outcome", "reason", "min_free_width_m",
               "needed_width_m", "min_clearance_m", "min_clearance_flying_m", "max_lateral_error_m", "max_reference_offset_m", "avg_speed_m_s",
               "duration_s", "flight_time_s", "wall_s")


def flight_row(r: Mapping[str, Any]) -> dict:
    merged = {**r["spec"], **r["metrics"]}
    merged["family"] = r["metrics"].get("family") or family_of(r["spec"])
    return {k: merged.get(k) for k in FLIGHT_KEYS if k in merged}


def summarize_suite(results: Sequence[Mapping[str, Any]]) -> dict:
    """Overall and per-family figures (families in the generator's order) and one row per flight."""
    by: dict = {}
    for r in results:
        fam = r["metrics"].get("family") or family_of(r["spec"])
        by.setdefault(fam, []).append({**r["metrics"], "family": fam})
    order = [f for f in _families() if f in by] + sorted(f for f in by if f not in _families())
    return {OVERALL: aggregate([m for f in order for m in by[f]]),
            "families": {f: aggregate(by[f]) for f in order},
            "flights": [flight_row(r) for r in results]}


# --- markdown ----------------------------------------------------------------------------------

def _count_ci(k: int, n: int, ci) -> str:
    return f"{k}/{n}{_ci_text(ci, pct=True)}" if n else "—"


def suite_markdown(summary: Mapping[str, Any]) -> str:
    """A docs/results.md section: the suite's table per family and overall, with its command."""
    meta = summary.get("meta", {})
    rows = []
    for fam, a in [*summary["families"].items(), (OVERALL, summary[OVERALL])]:
        rows.append([f"**{fam}**" if fam == OVERALL else fam, str(a["tunnels"]), str(a["passable"]),
                     _count_ci(a["success_passable"], a["passable"], a["success_ci95"]),
                     _count_ci(a["refused_impassable"], a["impassable"], a["refusal_ci95"]),
                     str(a["refused_passable"]),
                     f"{a['collisions']}{_ci_text(a['collision_ci95'], pct=True)}",
                     str(a["timeouts"]), str(a["other"]),
                     _fmt(a["mean_speed_m_s"], 2) + _ci_text(a["mean_speed_ci95"], 2),
                     _fmt(a["min_clearance_in_tunnel_m"], 3),
                     f"{_fmt(a.get('mean_max_lateral_error_m'), 3)} / {_fmt(a.get('max_lateral_error_m'), 3)}",
                     _fmt(a.get("mean_max_reference_offset_m"), 3), "; ".join(a["failure_reasons"]) or "—"])
    head = ["family", "tunnels", "passable", "success / passable [95 % CI]", "refused / impassable [95 % CI]",
            "refused though passable", "collisions [95 % CI]", "time-outs", "other", "mean speed [m/s] [95 % CI]",
            "min in-tunnel clearance [m]", "lateral tracking error [m] (mean of max / max)",
            "reference off centre [m] (mean of max)", "failure reasons"]
    out = ["## Generated tunnels (suite)", ""]
    if meta.get("command"):
        prov = f" at commit `{meta['git_commit']}`" if meta.get("git_commit") else ""
        out += [f"Generated by `{meta['command']}`{prov} ({meta.get('flights', '?')} flights, "
                f"{meta.get('wall_s', 0.0) / 60:.1f} min wall time). Tunnel i is family i mod 7 of "
                "`dapcf.tunnel_generator` drawn with seed S + i and flown once with the default system "
                f"(MDNMPC + INDI, adaptive speed, `{meta.get('realisation', DEFAULT_REALISATION)}` plant, flight "
                "seed S + i); passable is the generator's label. Success over the passable tunnels, correct "
                "refusals over the impassable ones, collisions over all; mean speed over the successful flights; "
                "the clearance is the exact minimum inside the tunnel over every flight, before any landing; the lateral tracking error "
                "(true minus reference across the section) and the reference's offset from the centre line are "
                "each flight's largest inside the tunnel. Intervals 95 % "
                "(Wilson; bootstrap for the speed).", ""]
    out += [_table(head, rows), ""]
    return "\n".join(out)


# --- command line ------------------------------------------------------------------------------

def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = _Parser(prog="python -m dapcf.experiments suite", description=__doc__.split("\n\n")[0],
                 epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tunnels", type=int, default=14, help="tunnels (or contraction flights) to fly (default 14)")
    ap.add_argument("--seed", type=int, default=1000, help="seed of the first tunnel and flight (default 1000)")
    ap.add_argument("--families", help="comma-separated families flown in turn (default: all seven)")
    ap.add_argument("--contraction", type=float, metavar="C_M",
                    help="fly the fixed contraction with C_M metres a side instead of generated tunnels")
    ap.add_argument("--narrow-length", type=float, default=1.0, metavar="M",
                    help="length of the fixed contraction's narrow part (default 1.0 m)")
    ap.add_argument("--params", metavar="FILE.yaml", help="FlightParams fields (a nested mapping) for every flight")
    ap.add_argument("--realisation", metavar="PROFILE", default=DEFAULT_REALISATION,
                    help=f"plant profile of configs/realisations.yaml ({', '.join(profile_names())}; "
                         f"default {DEFAULT_REALISATION})")
    ap.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"writes suite.csv and suite.md (default {DEFAULT_OUT})")
    ap.add_argument("--json", action="store_true", help="print one JSON object with the results on stdout")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if a.tunnels < 1:
        raise UsageError(f"--tunnels: must be ≥ 1, got {a.tunnels}")
    if not (0 <= a.seed < 2**63 - 2**20):
        raise UsageError(f"--seed: must be in [0, 2^63), got {a.seed}")
    if a.workers is not None and a.workers < 1:
        raise UsageError(f"--workers: must be ≥ 1, got {a.workers}")
    if a.families is not None:
        fams = [f.strip() for f in a.families.split(",") if f.strip()]
        bad = [f for f in fams if f not in _families()]
        if bad or not fams:
            raise UsageError(f"--families: unknown family '{bad[0] if bad else a.families}' "
                             f"(families: {', '.join(_families())})")
        a.families = fams
    if a.contraction is not None and a.families is not None:
        raise UsageError("--contraction and --families exclude each other")
    if a.contraction is not None and not (math.isfinite(a.contraction) and 0.0 < a.contraction < 0.2):
        raise UsageError(f"--contraction: must be in (0, 0.2) m, got {a.contraction}")
    if not (math.isfinite(a.narrow_length) and 0.1 <= a.narrow_length <= 5.0):
        raise UsageError(f"--narrow-length: must be in [0.1, 5] m, got {a.narrow_length}")
    try:
        profile_fields(a.realisation)
    except ConfigError as e:
        raise UsageError(str(e)) from None
    a.params_data = None
    if a.params is not None:
        from .. import config
        from .._core import FlightParams

        try:
            data = config.load_yaml(a.params)
            if not isinstance(data, Mapping):
                raise ConfigError(f"{a.params}: must hold a mapping of FlightParams fields")
            config.build(FlightParams, data, path="params")  # unknown or out-of-bounds fields fail here
        except (ConfigError, OSError) as e:
            raise UsageError(f"--params: {e}") from None
        a.params_data = json.loads(json.dumps(dict(data)))
    out_dir(a.out)
    return a


def main(argv: Optional[list[str]] = None) -> int:
    from .cli import _jsonable

    argv = list(sys.argv[1:] if argv is None else argv)
    a = parse_sub(parse_args, argv, "dapcf.experiments suite")
    if a is None:
        return 2
    if a.contraction is not None:
        specs = contraction_specs(a.tunnels, a.seed, a.contraction, a.narrow_length, a.realisation, a.params_data)
    else:
        specs = suite_specs(a.tunnels, a.seed, a.families, a.realisation, a.params_data)
    prov = provenance()  # the tree the flights ran from
    start = time.perf_counter()
    results = fly_specs(specs, a, "dapcf.experiments suite", desc="tunnels")
    if results is None:
        return 2
    summary = summarize_suite(results)
    summary["meta"] = {"command": "python -m dapcf.experiments suite " + " ".join(shlex.quote(x) for x in argv),
                       "tunnels": a.tunnels, "seed": a.seed, "realisation": a.realisation,
                       "wall_s": time.perf_counter() - start, "flights": len(results), **prov}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "suite.csv", [{**r["spec"], **r["metrics"]} for r in results])
    (out / "suite.md").write_text(suite_markdown(summary))
    if a.json:
        print(json.dumps(_jsonable(summary)))
    else:
        print(f"dapcf.experiments suite: {len(results)} flights in {summary['meta']['wall_s']:.0f} s; "
              f"wrote {out / 'suite.md'}", file=sys.stderr)
    return 0
