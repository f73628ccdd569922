"""Outputs of a batch: one CSV per experiment (one row per flight), a markdown report with our
numbers beside the paper's (DESIGN §8) and PNG figures."""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .batches import (BASELINE_CONTROLLERS, CONTROLLERS, FIGURE_TUNNEL, FIXED_SPEEDS_M_S, HOVER_HEIGHTS_M, POLICIES,
                      TUNNELS)
from .stats import wilson_ci

# The paper's numbers (real flights, DESIGN §8 / paper §IV and Table III), for comparison only.
PAPER = {
    "hover": {"0.2": {"f_z": 1.4, "mdnmpc": 0.042, "indi": 0.013},
              "0.6": {"f_z": 0.5, "mdnmpc": 0.014, "indi": 0.008},
              "1.0": {"f_z": 1.3, "mdnmpc": 0.020, "indi": 0.012}},
    "circle": {"mdnmpc": {"rmse_m": 0.054, "max_error_m": 0.117, "max_vel_error_m_s": 0.142},
               "mdnmpc_indi": {"rmse_m": 0.030, "max_error_m": 0.060, "max_vel_error_m_s": 0.088}},
    "lemniscate": {"mdnmpc": {"rmse_m": 0.163, "max_error_m": 0.286, "max_vel_error_m_s": 0.522},
                   "mdnmpc_indi": {"rmse_m": 0.095, "max_error_m": 0.171, "max_vel_error_m_s": 0.340}},
    "tunnels": {"straight": {"avg_disturbance": 1.80, "avg_speed_m_s": 0.47, "max_speed_m_s": 0.93, "duration_s": 8.34},
                "sloped": {"avg_disturbance": 1.50, "avg_speed_m_s": 0.64, "max_speed_m_s": 1.05, "duration_s": 6.63},
                "curved": {"avg_disturbance": 1.91, "avg_speed_m_s": 0.50, "max_speed_m_s": 0.72, "duration_s": 7.28}},
}


def _fmt(x: Any, nd: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, float):
        return "—" if not math.isfinite(x) else f"{x:.{nd}f}"
    return str(x)


def _pct(x: Optional[float]) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"


def _reduction(a: Optional[float], b: Optional[float]) -> str:
    if a is None or b is None or a <= 0:
        return "—"
    return f"{100 * (a - b) / a:+.0f} %".replace("+", "−", 1) if b < a else f"+{100 * (b - a) / a:.0f} %"


def write_csv(path: Path, rows: Sequence[Mapping]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cols: list = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


# --- markdown sections ---------------------------------------------------------------------------

def md_hover(s: Mapping) -> str:
    body = []
    t = {(r["height_m"], r["controller"]): r for r in s["table"]}
    for h in HOVER_HEIGHTS_M:
        a, b = t[(h, "mdnmpc")], t[(h, "mdnmpc-indi")]
        p = PAPER["hover"][f"{h:.1f}"]
        body.append([f"{h:.1f} m", f"{_fmt(a['mean_error_m'])}{_ci_text(a.get('mean_error_ci95'))}",
                     f"{_fmt(b['mean_error_m'])}{_ci_text(b.get('mean_error_ci95'))}",
                     _reduction(a["mean_error_m"], b["mean_error_m"]),
                     f"{p['mdnmpc']:.3f} → {p['indi']:.3f}",
                     _fmt(b["f_hat_z_N"], 2), _fmt(b["f_true_z_N"], 2), f"≈{p['f_z']}", _fmt(b["tau_hat_Nm"], 3),
                     f"{a['completed']}/{a['trials']} ({a['collided']} coll.)",
                     f"{b['completed']}/{b['trials']} ({b['collided']} coll.)"])
    return _table(["height", "MDNMPC error [m] (mean [95 % CI])", "MDNMPC+INDI error [m]", "change", "paper MDNMPC → INDI [m]",
                   "est. f_z [N]", "true f_z [N]", "paper f_z [N]", "est. |τ| [N·m]", "MDNMPC completed",
                   "MDNMPC+INDI completed"], body)


def md_tracking(name: str, s: Mapping) -> str:
    t = {r["controller"]: r for r in s["table"]}
    a, b = t["mdnmpc"], t["mdnmpc-indi"]
    p = PAPER[name]
    body = []
    cis = {"rmse_m": "rmse_ci95", "max_vel_error_m_s": "max_vel_error_ci95"}
    for k, label in (("rmse_m", "RMSE [m]"), ("max_error_m", "max position error [m]"),
                     ("max_vel_error_m_s", "max velocity error [m/s]")):
        body.append([label, _fmt(a[k]) + _ci_text(a.get(cis.get(k, ""))), _fmt(b[k]) + _ci_text(b.get(cis.get(k, ""))),
                     _reduction(a[k], b[k]),
                     f"{p['mdnmpc'][k]:.3f} → {p['mdnmpc_indi'][k]:.3f}"])
    body.append(["flights completed", f"{a['completed']}/{a['trials']}", f"{b['completed']}/{b['trials']}", "", ""])
    return _table(["metric", "MDNMPC", "MDNMPC+INDI", "change", "paper MDNMPC → INDI"], body)


def _odometry_cells(x: Mapping) -> list:
    """Odometry error RMS and degenerate time, mean [95 % CI]."""
    return [_fmt(x.get("odometry_error_rms_m"), 4) + _ci_text(x.get("odometry_error_rms_ci95"), 4),
            _fmt(x.get("degenerate_time_fraction"), 3) + _ci_text(x.get("degenerate_time_fraction_ci95"), 3)]


def md_tunnels(s: Mapping) -> str:
    body = []
    for r in s["table"]:
        p = PAPER["tunnels"][r["tunnel"]]
        body.append([r["tunnel"], f"{r['successes']}/{r['trials']}{_ci_text(r.get('success_ci95'), pct=True)}",
                     f"{_fmt(r['avg_disturbance'], 2)} ({p['avg_disturbance']:.2f})",
                     f"{_fmt(r['avg_speed_m_s'], 2)} ({p['avg_speed_m_s']:.2f})",
                     f"{_fmt(r['max_speed_m_s'], 2)} ({p['max_speed_m_s']:.2f})",
                     f"{_fmt(r['duration_s'], 2)}{_ci_text(r.get('duration_ci95'), 2)} ({p['duration_s']:.2f})",
                     _fmt(r.get("time_to_exit_s"), 2) + _ci_text(r.get("time_to_exit_ci95"), 2),
                     _fmt(r.get("lateral_error_max_m"), 3) + _ci_text(r.get("lateral_error_max_ci95")),
                     _fmt(r.get("vertical_error_max_m"), 3) + _ci_text(r.get("vertical_error_max_ci95")),
                     _fmt(r["min_clearance_m"], 3), *_odometry_cells(r), r["failures"] or "—"])
    return _table(["tunnel", "success", "avg disturbance (paper)", "avg speed [m/s] (paper)", "max speed [m/s] (paper)",
                   "duration [s] [95 % CI] (paper)", "time to exit [s]", "max lateral error [m]",
                   "max vertical error [m]", "min clearance in the tunnel [m]", "odometry error RMS [m]",
                   "degenerate time", "failure reasons"], body)


def md_ablation(s: Mapping) -> str:
    body = []
    for r in s["table"]:
        body.append([r["tunnel"], r["policy"], r.get("controller", "—"),
                     f"{r['successes']}/{r['trials']}{_ci_text(r.get('success_ci95'), pct=True)}",
                     _pct(r["collision_rate"]), _fmt(r["duration_s"], 2) + _ci_text(r.get("duration_ci95"), 2),
                     _fmt(r["avg_speed_m_s"], 2), _fmt(r["max_speed_m_s"], 2), _fmt(r.get("tracking_rmse_m"), 3),
                     _fmt(r.get("max_tracking_error_m"), 3), _fmt(r.get("lateral_error_max_m"), 3),
                     _fmt(r.get("vertical_error_max_m"), 3), _fmt(r.get("min_clearance_in_tunnel_m"), 3),
                     *_odometry_cells(r), r["failures"] or "—"])
    return _table(["tunnel", "policy", "controller", "success [95 % CI]", "collisions", "duration [s] [95 % CI]",
                   "avg speed [m/s]", "max speed [m/s]", "tracking RMSE [m]", "max tracking error [m]",
                   "max lateral error [m]", "max vertical error [m]", "min clearance in the tunnel [m]",
                   "odometry error RMS [m]", "degenerate time", "failure reasons"], body)


# --- the same batch with another plant or perception -----------------------------------------------

def _hover_gain(t: Mapping, h: float) -> Optional[float]:
    a, b = t[(h, "mdnmpc")]["mean_error_m"], t[(h, "mdnmpc-indi")]["mean_error_m"]
    return None if a is None or b is None or a <= 0 else (a - b) / a


def md_comparison(axis: str, primary: str, summaries: Mapping[str, Mapping], other: str,
                  others: Mapping[str, Mapping]) -> str:
    """The batch's key figures with ``primary`` beside the same flights (same seeds) with
    ``other``, on one comparison ``axis``: "realisation" (the plant's profile) or "perception"
    (which also shows the state estimate's quality: odometry error and degenerate time)."""
    perception = axis == "perception"
    head = lambda what: [f"{what} ({primary})", f"{what} ({other})"]  # noqa: E731
    parts = []
    if "hover" in summaries and "hover" in others:
        ta = {(r["height_m"], r["controller"]): r for r in summaries["hover"]["table"]}
        tb = {(r["height_m"], r["controller"]): r for r in others["hover"]["table"]}
        body = []
        for h in HOVER_HEIGHTS_M:
            row = [f"{h:.1f} m"]
            for c in CONTROLLERS:
                for t in (ta, tb):
                    x = t[(h, c)]
                    row.append(f"{_fmt(x['mean_error_m'])}{_ci_text(x.get('mean_error_ci95'))} "
                               f"({x['trials'] - x.get('held', x['trials'])} failed)")
            row += [_pct(_hover_gain(ta, h)), _pct(_hover_gain(tb, h))]
            body.append(row)
        parts += ["Hover beside the wall, mean error [m] over the hovers that held [95 % CI]:", "",
                  _table(["height"] + head("MDNMPC") + head("MDNMPC+INDI") + head("INDI's reduction"), body), ""]
    rows = []
    for name in ("circle", "lemniscate"):
        if name in summaries and name in others:
            ta = {r["controller"]: r for r in summaries[name]["table"]}
            tb = {r["controller"]: r for r in others[name]["table"]}
            row = [name]
            for c in CONTROLLERS:
                for t in (ta, tb):
                    row.append(f"{_fmt(t[c]['rmse_m'])}{_ci_text(t[c].get('rmse_ci95'))}")
            row += [_reduction(ta["mdnmpc"]["rmse_m"], ta["mdnmpc-indi"]["rmse_m"]),
                    _reduction(tb["mdnmpc"]["rmse_m"], tb["mdnmpc-indi"]["rmse_m"])]
            rows.append(row)
    if rows:
        parts += ["Tracking RMSE [m] [95 % CI]:", "",
                  _table(["trajectory"] + head("MDNMPC") + head("MDNMPC+INDI") + head("change"), rows), ""]
    if "tunnels" in summaries and "tunnels" in others:
        ta = {r["tunnel"]: r for r in summaries["tunnels"]["table"]}
        tb = {r["tunnel"]: r for r in others["tunnels"]["table"]}
        body = []
        for tn in TUNNELS:
            a, b = ta[tn], tb[tn]
            row = ([tn] + [f"{x['successes']}/{x['trials']}{_ci_text(x.get('success_ci95'), pct=True)}" for x in (a, b)]
                   + [_fmt(x["duration_s"], 2) + _ci_text(x.get("duration_ci95"), 2) for x in (a, b)]
                   + [_fmt(x.get("lateral_error_max_m"), 3) for x in (a, b)]
                   + [_fmt(x["min_clearance_m"], 3) for x in (a, b)])
            if perception:  # what the estimate was worth, and why the flights failed
                oa, ob = _odometry_cells(a), _odometry_cells(b)
                row += [oa[0], ob[0], oa[1], ob[1], a["failures"] or "—", b["failures"] or "—"]
            body.append(row)
        header = (["tunnel"] + head("success") + head("duration [s]") + head("max lateral error [m]")
                  + head("min clearance [m]"))
        if perception:
            header += head("odometry error RMS [m]") + head("degenerate time") + head("failure reasons")
        parts += ["Tunnels, full DAPCF:", "", _table(header, body), ""]
    if "ablation" in summaries and "ablation" in others:
        ta = {(r["tunnel"], r["policy"]): r for r in summaries["ablation"]["table"]}
        tb = {(r["tunnel"], r["policy"]): r for r in others["ablation"]["table"]}
        body = []
        for pol in POLICIES:
            row = [pol]
            for t in (ta, tb):
                n = sum(t[(tn, pol)]["trials"] for tn in TUNNELS if (tn, pol) in t)
                k = sum(t[(tn, pol)]["successes"] for tn in TUNNELS if (tn, pol) in t)
                row.append(f"{k}/{n}{_ci_text(wilson_ci(k, n), pct=True)}")
            body.append(row)
        parts += ["Ablation, successes over the three tunnels [95 % CI]:", "",
                  _table(["policy"] + head("success"), body), ""]
        if perception:
            body = []
            for tn in TUNNELS:
                for pol in POLICIES:
                    if (tn, pol) not in ta or (tn, pol) not in tb:
                        continue
                    a, b = ta[(tn, pol)], tb[(tn, pol)]
                    oa, ob = _odometry_cells(a), _odometry_cells(b)
                    body.append([tn, pol]
                                + [f"{x['successes']}/{x['trials']}{_ci_text(x.get('success_ci95'), pct=True)}"
                                   for x in (a, b)]
                                + [_fmt(x["duration_s"], 2) + _ci_text(x.get("duration_ci95"), 2) for x in (a, b)]
                                + [_fmt(x.get("lateral_error_max_m"), 3) for x in (a, b)]
                                + [_fmt(x.get("min_clearance_in_tunnel_m"), 3) for x in (a, b)]
                                + [oa[0], ob[0], oa[1], ob[1], a["failures"] or "—", b["failures"] or "—"])
            parts += ["Ablation per tunnel and policy (duration and lateral error over the successful flights, "
                      "odometry over every flight):", "",
                      _table(["tunnel", "policy"] + head("success") + head("duration [s]")
                             + head("max lateral error [m]") + head("min clearance [m]")
                             + head("odometry error RMS [m]") + head("degenerate time") + head("failure reasons"),
                             body), ""]
    return "\n".join(parts)


# The section a comparison axis writes: its heading's noun and what the primary setting is.
COMPARISON_SECTIONS = {
    "realisation": ("plant", "Every table above flies plants drawn from the `{primary}` profile of "
                             "configs/realisations.yaml (docs/vehicle.md); the same flights (same seeds and commands) "
                             "with the `{other}` profile give:"),
    "perception": ("perception", "Every table above flies with `{primary}` perception (`fly --perception`, "
                                 "docs/perception.md); the same flights (same seeds, plants and commands) with "
                                 "`{other}` perception give (odometry error = the state estimate against the truth, "
                                 "RMS over the flight; degenerate time = the share of the flight the estimator "
                                 "reported a degenerate direction; both means [95 % CI] over every flight):"),
}


def provenance() -> dict:
    """How the numbers were made: the commit, the core's build flags and the CPU."""
    import json as _json

    from .. import _core
    from ..fly import _cpu_model, git_commit

    return {"git_commit": git_commit(), "build": _json.dumps(dict(getattr(_core, "build_info", {})), sort_keys=True),
            "cpu": _cpu_model()}


def _ci_text(ci: Optional[Sequence[float]], nd: int = 3, pct: bool = False) -> str:
    if not ci:
        return ""
    if pct:
        return f" [{100 * ci[0]:.0f}–{100 * ci[1]:.0f} %]"
    return f" [{ci[0]:.{nd}f}, {ci[1]:.{nd}f}]"


def findings(summaries: Mapping[str, Mapping], comparison: Optional[Mapping] = None) -> list:
    """The notes that carry numbers, written from this run's own summaries (nothing measured
    by hand): INDI against the MDNMPC baseline (and, with a ``comparison`` batch of another
    plant, how much of INDI's hover gain each plant keeps against the paper's), the adaptive
    policy against fixed limits, and the speed actually flown under the fastest fixed limit."""
    out = []
    if comparison and "hover" in summaries and "hover" in comparison["summaries"]:
        ta = {(r["height_m"], r["controller"]): r for r in summaries["hover"]["table"]}
        tb = {(r["height_m"], r["controller"]): r for r in comparison["summaries"]["hover"]["table"]}
        paper = [(PAPER["hover"][f"{h:.1f}"]["mdnmpc"] - PAPER["hover"][f"{h:.1f}"]["indi"])
                 / PAPER["hover"][f"{h:.1f}"]["mdnmpc"] for h in HOVER_HEIGHTS_M]
        gains = lambda t: [_hover_gain(t, h) for h in HOVER_HEIGHTS_M]  # noqa: E731
        text = lambda g: ", ".join(_pct(x) for x in g)  # noqa: E731
        ga, gb = gains(ta), gains(tb)
        inside = lambda g: sum(1 for x in g if x is not None and min(paper) <= x <= max(paper))  # noqa: E731
        noun = COMPARISON_SECTIONS[comparison["axis"]][0]
        out.append(f"INDI's hover error reduction at {', '.join(f'{h:.1f}' for h in HOVER_HEIGHTS_M)} m: "
                   f"{text(ga)} with the `{comparison['primary']}` {noun}, {text(gb)} with the "
                   f"`{comparison['other']}` {noun}; the paper's real flights {text(paper)}. "
                   f"{inside(ga)}/{len(ga)} ({comparison['primary']}) and {inside(gb)}/{len(gb)} "
                   f"({comparison['other']}) of the heights fall inside the paper's range "
                   f"({_pct(min(paper))} … {_pct(max(paper))}).")
    if comparison and comparison["axis"] == "perception":
        out += perception_findings(summaries, comparison)
    if "hover" in summaries:
        t = {(r["height_m"], r["controller"]): r for r in summaries["hover"]["table"]}
        parts = []
        for h in HOVER_HEIGHTS_M:
            a, b = t[(h, "mdnmpc")], t[(h, "mdnmpc-indi")]
            parts.append(f"{h:.1f} m: {_fmt(a['mean_error_m'])}{_ci_text(a.get('mean_error_ci95'))} → "
                         f"{_fmt(b['mean_error_m'])}{_ci_text(b.get('mean_error_ci95'))} m "
                         f"({_reduction(a['mean_error_m'], b['mean_error_m'])}; MDNMPC failed "
                         f"{a['trials'] - a.get('held', a['trials'])}/{a['trials']}, INDI "
                         f"{b['trials'] - b.get('held', b['trials'])}/{b['trials']})")
        out.append("Hover, MDNMPC → MDNMPC+INDI mean error over the hovers that held [95 % CI]: " + "; ".join(parts)
                   + ". The paper's real flights: −40 … −69 %.")
    for name in ("circle", "lemniscate"):
        if name in summaries:
            t = {r["controller"]: r for r in summaries[name]["table"]}
            a, b = t["mdnmpc"], t["mdnmpc-indi"]
            out.append(f"{name.capitalize()}: RMSE {_fmt(a['rmse_m'])}{_ci_text(a.get('rmse_ci95'))} → "
                       f"{_fmt(b['rmse_m'])}{_ci_text(b.get('rmse_ci95'))} m, maximum velocity error "
                       f"{_fmt(a['max_vel_error_m_s'])}{_ci_text(a.get('max_vel_error_ci95'))} → "
                       f"{_fmt(b['max_vel_error_m_s'])}{_ci_text(b.get('max_vel_error_ci95'))} m/s "
                       f"({_reduction(a['max_vel_error_m_s'], b['max_vel_error_m_s'])}).")
    if "ablation" in summaries:
        t = {(r["tunnel"], r["policy"]): r for r in summaries["ablation"]["table"]}
        for tn in TUNNELS:
            ad = t.get((tn, "adaptive"))
            if ad is None:
                continue
            parts = []
            for pol in POLICIES:
                r = t.get((tn, pol))
                if r is None or pol == "adaptive" or not pol.startswith("fixed-"):
                    continue
                parts.append(f"{pol} {r['successes']}/{r['trials']}{_ci_text(r.get('success_ci95'), pct=True)}, "
                             f"{_fmt(r['duration_s'], 2)}{_ci_text(r.get('duration_ci95'), 2)} s, max speed flown "
                             f"{_fmt(r['max_speed_m_s'], 2)} m/s")
            base = []
            for pol in ("no-indi",) + BASELINE_CONTROLLERS + ("se3-baseline",):
                r = t.get((tn, pol))
                if r is None:
                    continue
                base.append(f"{pol} {r['successes']}/{r['trials']}{_ci_text(r.get('success_ci95'), pct=True)}, "
                            f"RMSE {_fmt(r.get('tracking_rmse_m'))}, max lateral {_fmt(r.get('lateral_error_max_m'))} m")
            if base:
                out.append(f"Controllers, {tn} (adaptive speed; success [95 % CI], tracking over the successful "
                           f"flights): DAPCF (MDNMPC+INDI) {ad['successes']}/{ad['trials']}"
                           f"{_ci_text(ad.get('success_ci95'), pct=True)}, RMSE {_fmt(ad.get('tracking_rmse_m'))}, "
                           f"max lateral {_fmt(ad.get('lateral_error_max_m'))} m; " + "; ".join(base) + ".")
            out.append(f"Ablation, {tn}: adaptive {ad['successes']}/{ad['trials']}"
                       f"{_ci_text(ad.get('success_ci95'), pct=True)}, {_fmt(ad['duration_s'], 2)}"
                       f"{_ci_text(ad.get('duration_ci95'), 2)} s; " + "; ".join(parts) + ".")
    return out


def perception_findings(summaries: Mapping[str, Mapping], comparison: Mapping) -> list:
    """What the other perception setting changes: per tunnel, full DAPCF's success and odometry
    error under both settings, and which fixed limits of the ablation still get through."""
    out = []
    pa, pb = comparison["primary"], comparison["other"]
    succ = lambda r: f"{r['successes']}/{r['trials']}{_ci_text(r.get('success_ci95'), pct=True)}"  # noqa: E731
    odo = lambda r: (f"odometry error RMS {_fmt(r.get('odometry_error_rms_m'), 4)}"  # noqa: E731
                     f"{_ci_text(r.get('odometry_error_rms_ci95'), 4)} m, degenerate "
                     f"{_fmt(r.get('degenerate_time_fraction'), 3)}{_ci_text(r.get('degenerate_time_fraction_ci95'))}")
    if "tunnels" in summaries and "tunnels" in comparison["summaries"]:
        ta = {r["tunnel"]: r for r in summaries["tunnels"]["table"]}
        tb = {r["tunnel"]: r for r in comparison["summaries"]["tunnels"]["table"]}
        parts = [f"{tn}: {succ(ta[tn])} ({odo(ta[tn])}) with `{pa}`, {succ(tb[tn])} ({odo(tb[tn])}) with `{pb}`"
                 for tn in TUNNELS if tn in ta and tn in tb]
        out.append("Perception, full DAPCF (success [95 % CI]): " + "; ".join(parts) + ".")
    if "ablation" in summaries and "ablation" in comparison["summaries"]:
        ta = {(r["tunnel"], r["policy"]): r for r in summaries["ablation"]["table"]}
        tb = {(r["tunnel"], r["policy"]): r for r in comparison["summaries"]["ablation"]["table"]}
        for tn in TUNNELS:
            parts = [f"{pol} {succ(ta[(tn, pol)])} → {succ(tb[(tn, pol)])}" for pol in POLICIES
                     if (pol == "adaptive" or pol.startswith("fixed-")) and (tn, pol) in ta and (tn, pol) in tb]
            if parts:
                out.append(f"Perception, ablation {tn} (success `{pa}` → `{pb}` [95 % CI]): " + "; ".join(parts) + ".")
    return out


def markdown(summaries: Mapping[str, Mapping], meta: Mapping[str, Any], figures: Mapping[str, str]) -> str:
    prov = ""
    if meta.get("git_commit"):
        prov = (f" Commit `{meta['git_commit']}`, core build `{meta.get('build', '')}`, CPU "
                f"{meta.get('cpu', 'unknown')}.")
    setting = ""
    if meta.get("perception") or meta.get("realisation"):
        setting = (f" Perception `{meta.get('perception', 'ideal')}` (`--perception`), plants drawn from the "
                   f"`{meta.get('realisation', '')}` profile (`--realisation`).")
    out = ["# DAPCF experiments: our simulation beside the paper",
           "",
           f"Generated by `{meta['command']}` ({meta['trials']} trial(s) per configuration, seeds "
           f"{meta['seed']}…{meta['seed'] + meta['trials'] - 1}; {meta['flights']} flights, "
           f"{meta['wall_s'] / 60:.1f} min wall time on {meta['runner']}).{setting}{prov} This file is written whole by "
           "that command; nothing in it is edited by hand. Our numbers come from the simulator; the paper's "
           "are real flights (DESIGN §8). Errors are ground truth against the reference; intervals are 95 %.",
           ""]
    fig = lambda k, cap: [f"![{cap}]({figures[k]})", ""] if k in figures else []  # noqa: E731
    if "hover" in summaries:
        out += ["## Hover 0.3 m from a side wall (paper Fig. \"hovering\")", "",
                f"Scene `wall-room` (floor, ceiling at 1.2 m, wall at y = 0), hover at (0, 0.3, h) for "
                f"{meta.get('hover_s', 12):g} s; errors after the first {min(2.0, 0.25 * meta.get('hover_s', 12)):g} s "
                "(a hover that collides or does not finish is a failure: counted in the completed columns, not in the "
                "error means). est. = the dual-loop "
                "observer's mean f̂_ext,z (MDNMPC+INDI flights); true = the simulator's.", "",
                md_hover(summaries["hover"]), ""] + fig("hover", "hover")
    if "circle" in summaries:
        out += ["## Circle (paper Fig. \"tracking\" A)", "",
                "Scene `circle-room`: 4 × 4 m circle at 0.85 m, take-off at 0.10 m, four 0.6 m boxes under and "
                "beside the path; ≤ 1.0 m/s, ≤ 4.0 m/s², two laps. Errors over the laps (after the climb).", "",
                md_tracking("circle", summaries["circle"]), ""] + fig("circle", "circle")
    if "lemniscate" in summaries:
        out += ["## Lemniscate (paper Fig. \"tracking\" B)", "",
                "Scene `lemniscate-room`: 8 × 4 m lemniscate, 0.3–0.9 m high, start at 0.6 m, ≤ 5.0 m/s, "
                "≤ 8.0 m/s², two laps, a 6.9 m/s fan jet across the crossing point.", "",
                md_tracking("lemniscate", summaries["lemniscate"]), ""] + fig("lemniscate", "lemniscate")
    if "tunnels" in summaries:
        out += ["## Tunnels (paper Table III)", "",
                "Full DAPCF (adaptive speed, MDNMPC + dual-loop INDI). Speeds, disturbance and duration are means "
                "over the successful flights; the paper's value in brackets.", "",
                md_tunnels(summaries["tunnels"]), ""] + fig("tunnels", "sloped tunnel")
    if "ablation" in summaries:
        out += ["## Ablation", "",
                "Per tunnel and seed: adaptive speed (DAPCF) vs fixed "
                + " / ".join(f"{v:.1f}" for v in FIXED_SPEEDS_M_S) + " m/s (MDNMPC + INDI); "
                "`paper-weights` = DAPCF with Table II's world-frame position weight (no cross-track weight, "
                "docs/mdnmpc.md); `no-indi` = adaptive speed with the MDNMPC alone; `mdnmpc-integral`, `se3-tuned`, `se3-integral` and "
                "`pid-cascade` = adaptive speed with that baseline controller (`fly --controller`, on the state "
                "estimate, tuned gains of configs/controllers/); `se3-baseline` = RotorPy's SE3 geometric "
                "controller (default gains, true state) flying the adaptive flight's reference in our simulator. "
                "Duration and speed over the successful flights.", "",
                md_ablation(summaries["ablation"]), ""] + fig("ablation", "ablation")
    cmp = meta.get("comparison")
    if cmp:
        noun, text = COMPARISON_SECTIONS[cmp["axis"]]
        out += [f"## The {noun}: `{cmp['primary']}` beside `{cmp['other']}`", "",
                text.format(primary=cmp["primary"], other=cmp["other"]), "",
                md_comparison(cmp["axis"], cmp["primary"], summaries, cmp["other"], cmp["summaries"])]
    found = findings(summaries, cmp)
    if found:
        out += ["## Findings (from this run's numbers)", ""] + [f"- {n}" for n in found] + [""]
    if meta.get("notes"):
        out += ["## Notes", ""] + [f"- {n}" for n in meta["notes"]] + [""]
    return "\n".join(out)


# --- figures -----------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(results: Sequence[Mapping], **match) -> Optional[Mapping]:
    for r in results:
        if "series" in r and all(r["spec"].get(k) == v for k, v in match.items()):
            return {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in r["series"].items()}
    return None


def figure_hover(results: Sequence[Mapping], summary: Mapping, path: Path) -> bool:
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), constrained_layout=True)
    colors = {"mdnmpc": "tab:red", "mdnmpc-indi": "tab:blue"}
    # (B) error distributions per height and controller (first trial).
    ax = axes[0, 0]
    data, pos, cols = [], [], []
    for i, h in enumerate(HOVER_HEIGHTS_M):
        for j, c in enumerate(CONTROLLERS):
            s = _series(results, height_m=h, controller=c)
            if s is None:
                continue
            sel = (s["t_s"] >= s["t0_s"]) & (s["t_s"] <= s["t1_s"])
            data.append(s["error_m"][sel])
            pos.append(i * 3 + j)
            cols.append(colors[c])
    if not data:
        plt.close(fig)
        return False
    bp = ax.boxplot(data, positions=pos, widths=0.8, patch_artist=True, showfliers=False)
    for patch, c in zip(bp["boxes"], cols):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    ax.set_xticks([i * 3 + 0.5 for i in range(len(HOVER_HEIGHTS_M))], [f"{h} m" for h in HOVER_HEIGHTS_M])
    ax.set_ylabel("position error [m]")
    ax.set_title("(B) position error: MDNMPC (red) vs MDNMPC+INDI (blue)")
    # Mean errors over all trials.
    ax = axes[1, 0]
    t = {(r["height_m"], r["controller"]): r for r in summary["table"]}
    x = np.arange(len(HOVER_HEIGHTS_M))
    for j, c in enumerate(CONTROLLERS):
        m = [t[(h, c)]["mean_error_m"] or np.nan for h in HOVER_HEIGHTS_M]
        sd = [t[(h, c)]["std_error_m"] or 0.0 for h in HOVER_HEIGHTS_M]
        ax.bar(x + (j - 0.5) * 0.35, m, 0.35, yerr=sd, color=colors[c], alpha=0.7, label=c)
    ax.set_xticks(x, [f"{h} m" for h in HOVER_HEIGHTS_M])
    ax.set_ylabel("mean position error [m]")
    ax.legend(fontsize=8)
    ax.set_title("mean ± std over the trials")
    # (C) estimated force / torque per height (INDI flight).
    for i, h in enumerate(HOVER_HEIGHTS_M):
        s = _series(results, height_m=h, controller="mdnmpc-indi")
        if s is None:
            continue
        r, cidx = divmod(i + 1, 3)  # panels (0,1), (0,2), (1,1)
        ax = axes[r, cidx] if i < 2 else axes[1, 1]
        tt = s["t_s"]
        for k, lab, col in ((0, "f̂x", "tab:red"), (1, "f̂y", "tab:green"), (2, "f̂z", "tab:blue")):
            ax.plot(tt, s["f_hat_W"][:, k], color=col, lw=1, label=lab)
        ax.plot(tt, s["f_true_W"][:, 2], "k:", lw=1, label="true f_z")
        ax.set_title(f"(C) estimated force at {h} m")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("force [N]")
        ax.legend(fontsize=7, ncol=2)
    ax = axes[1, 2]
    for h, col in zip(HOVER_HEIGHTS_M, ("tab:brown", "tab:olive", "tab:purple")):
        s = _series(results, height_m=h, controller="mdnmpc-indi")
        if s is not None:
            ax.plot(s["t_s"], np.linalg.norm(s["tau_hat_B"], axis=1), color=col, lw=1, label=f"|τ̂| at {h} m")
    ax.set_title("(C) estimated torque magnitude")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("torque [N·m]")
    ax.legend(fontsize=7)
    fig.suptitle("Hover 0.3 m from a side wall (simulation)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def figure_tracking(name: str, results: Sequence[Mapping], world, path: Path) -> bool:
    plt = _plt()
    sa, sb = _series(results, controller="mdnmpc"), _series(results, controller="mdnmpc-indi")
    if sa is None and sb is None:
        return False
    fig = plt.figure(figsize=(13, 7.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 2)
    ax = fig.add_subplot(gs[:, 0])
    for b in world.boxes:
        lo, hi = np.asarray(b.min_m), np.asarray(b.max_m)
        ax.add_patch(plt.Rectangle(lo[:2], *(hi - lo)[:2], color="tab:brown", alpha=0.4))
    for f in world.fans if hasattr(world, "fans") else []:
        ax.plot(*np.asarray(f.position_m)[:2], "s", color="tab:cyan", ms=10, label="fan")
    ref = sb if sb is not None else sa
    ax.plot(ref["p_ref"][:, 0], ref["p_ref"][:, 1], "k--", lw=1, label="reference")
    for s, c, lab in ((sa, "tab:red", "MDNMPC"), (sb, "tab:blue", "MDNMPC+INDI")):
        if s is not None:
            ax.plot(s["p_true"][:, 0], s["p_true"][:, 1], color=c, lw=1, label=lab)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title("(2) top view")
    ax = fig.add_subplot(gs[0, 1])
    for s, c, lab in ((sa, "tab:red", "MDNMPC"), (sb, "tab:blue", "MDNMPC+INDI")):
        if s is not None:
            ax.plot(s["t_s"], s["error_m"], color=c, lw=1, label=lab)
    ax.axvspan(ref["t0_s"], ref["t1_s"], color="0.92", zorder=0, label="measured")
    ax.set_ylabel("position error [m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.set_title("(3) tracking error")
    ax = fig.add_subplot(gs[1, 1])
    if sb is not None:
        for k, lab, col in ((0, "f̂x", "tab:red"), (1, "f̂y", "tab:green"), (2, "f̂z", "tab:blue")):
            ax.plot(sb["t_s"], sb["f_hat_W"][:, k], color=col, lw=1, label=lab)
            ax.plot(sb["t_s"], sb["f_true_W"][:, k], color=col, lw=0.8, ls=":")
    ax.set_ylabel("force [N] (dotted: true)")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.set_title("(3) estimated disturbance (MDNMPC+INDI)")
    fig.suptitle(f"{name.capitalize()} trajectory (simulation)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def figure_tunnel(results: Sequence[Mapping], path: Path) -> bool:
    from ..plots import flight_figure
    from ..tunnels import make_world

    s = _series(results, tunnel=FIGURE_TUNNEL)
    if s is None:
        return False
    r = next(r for r in results if "series" in r and r["spec"]["tunnel"] == FIGURE_TUNNEL)
    tel = {k: np.asarray(v, dtype=float) for k, v in r["series"].items()}
    flight_figure(make_world(tunnel=FIGURE_TUNNEL), tel, path,
                  title=f"{FIGURE_TUNNEL} tunnel, DAPCF, seed {r['spec']['seed']}", summary=r["metrics"])
    return True


def figure_ablation(summary: Mapping, path: Path) -> bool:
    plt = _plt()
    t = {(r["tunnel"], r["policy"]): r for r in summary["table"]}
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), constrained_layout=True)
    x = np.arange(len(POLICIES))
    w = 0.8 / len(TUNNELS)
    for i, tn in enumerate(TUNNELS):
        sr = [100 * (t[(tn, p)]["success_rate"] or 0.0) for p in POLICIES]
        du = [t[(tn, p)]["duration_s"] or np.nan for p in POLICIES]
        axes[0].bar(x + (i - 1) * w, sr, w, label=tn)
        axes[1].bar(x + (i - 1) * w, du, w, label=tn)
    for ax, yl in zip(axes, ("success rate [%]", "traverse duration [s] (successful)")):
        ax.set_xticks(x, POLICIES, rotation=30, ha="right")
        ax.set_ylabel(yl)
        ax.legend(fontsize=8)
    axes[0].set_title("success over the trials")
    axes[1].set_title("duration")
    fig.suptitle("Ablation: speed policy and controller (simulation)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_figures(name: str, results: Sequence[Mapping], summary: Mapping, fig_dir: Path) -> Optional[Path]:
    fig_dir.mkdir(parents=True, exist_ok=True)
    path = fig_dir / f"{name}.png"
    if name == "hover":
        ok = figure_hover(results, summary, path)
    elif name in ("circle", "lemniscate"):
        from ..tunnels import make_world
        from .tasks import SCENES

        ok = figure_tracking(name, results, make_world(scene=SCENES[name]), path)
    elif name == "tunnels":
        ok = figure_tunnel(results, path)
    elif name == "ablation":
        ok = figure_ablation(summary, path)
    else:
        ok = False
    return path if ok else None


def relpath(p: Path, start: Path) -> str:
    return os.path.relpath(p, start)
