"""Paper-style figures of a flight: the path in the tunnel from above and from the side, and
speed, v_max and disturbance intensity over time (paper figs. "cloud" and "autoplanning").
A failed flight says so in the title, with its reason; a collision is marked where and when
it happened."""
from __future__ import annotations

import os
import re
from typing import Mapping, Optional

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.transforms import ScaledTranslation  # noqa: E402

ABORTED_PHASE = 9  # MissionPhase.aborted (telemetry "phase")
_COLLISION_AT = re.compile(r"collision at \(\s*([-+0-9.eE]+),\s*([-+0-9.eE]+),\s*([-+0-9.eE]+)\)")
_LEGEND = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, frameon=False)


def _tunnel_outline(world):
    L = world.tunnel_length
    s = np.linspace(0.0, L, max(2, int(L / 0.02) + 1))
    c = np.array([world.centerline_point(x) for x in s])
    tan = np.array([world.centerline_tangent(x) for x in s])
    size = np.array([world.cross_section_size(x) for x in s])
    left = np.cross(np.array([0.0, 0.0, 1.0]), tan)
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    return s, c, left, size


def collision_of(tel: Mapping[str, np.ndarray], summary: Optional[Mapping]) -> Optional[dict]:
    """Time and point of a flight's collision (summary reason / telemetry), or None."""
    if not summary or not summary.get("collided"):
        return None
    t = np.asarray(tel["t_s"], float)
    i = len(t) - 1
    if "phase" in tel:
        ab = np.flatnonzero(np.asarray(tel["phase"]) == ABORTED_PHASE)
        if len(ab):
            i = int(ab[0])
    m = _COLLISION_AT.search(str(summary.get("reason") or ""))
    if m:
        point = np.array([float(x) for x in m.groups()])
    else:
        p = np.asarray(tel["p_true"], float)
        ok = np.flatnonzero(np.isfinite(p[: i + 1, 0]))
        point = p[ok[-1]] if len(ok) else np.full(3, np.nan)
    return {"t_s": float(t[i]) if len(t) else float("nan"), "point": point}


def _status(summary: Optional[Mapping]) -> str:
    if not summary or "success" not in summary:
        return ""
    if summary["success"]:
        return "success"
    reason = str(summary.get("reason") or "unknown reason")
    word = "REFUSED" if summary.get("refused") or reason.startswith("refused") else "FAILED"
    return f"{word}: {reason}"


def flight_figure(world, tel: Mapping[str, np.ndarray], path: os.PathLike | str, title: str = "",
                  summary: Optional[Mapping] = None) -> None:
    """Write the figure of one flight to ``path`` (PNG)."""
    t = np.asarray(tel["t_s"], float)
    p = tel["p_true"] if np.isfinite(tel["p_true"]).any() else tel["p_est"]
    v = tel["v_true"] if np.isfinite(tel["v_true"]).any() else tel["v_est"]
    speed = np.linalg.norm(v, axis=1)
    hit = collision_of(tel, summary)
    status = _status(summary)
    failed = status.startswith(("FAILED", "REFUSED"))
    fig = plt.figure(figsize=(11, 8.5), constrained_layout=True)
    gs = fig.add_gridspec(3, 1, height_ratios=[1.1, 0.9, 1.2])
    ax_top, ax_side, ax_t = fig.add_subplot(gs[0]), fig.add_subplot(gs[1]), fig.add_subplot(gs[2])
    head = ", ".join(x for x in (title, status) if x)
    if head:
        fig.suptitle(head, color="firebrick" if failed else "black", fontsize=11,
                     fontweight="bold" if failed else "normal")

    ok = np.isfinite(p[:, 0])
    ref = np.asarray(tel["p_ref"], float)
    rok = np.isfinite(ref[:, 0])
    xy = [p[ok, :2], ref[rok, :2]]
    if world.has_tunnel:
        s, c, left, size = _tunnel_outline(world)
        for k, sign in enumerate((+1, -1)):
            wall = c + sign * 0.5 * size[:, :1] * left
            ax_top.plot(wall[:, 0], wall[:, 1], color="0.35", lw=2, label="tunnel walls" if k == 0 else None)
            xy.append(wall[:, :2])
        floor = c[:, 2] - 0.5 * size[:, 1]
        ceil = c[:, 2] + 0.5 * size[:, 1]
        ax_side.fill_between(s, floor - 0.05, floor, color="0.6", label="floor and ceiling")
        ax_side.fill_between(s, ceil, ceil + 0.05, color="0.6")
        ax_side.plot(s, c[:, 2], ":", color="0.5", lw=1, label="centre line")
        s_flight = np.asarray(tel["tunnel_s_m"], float)
        ax_side.set_xlabel("arc length along the tunnel s [m]")
        z_lo, z_hi = float(np.min(floor)) - 0.05, float(np.max(ceil)) + 0.05
    else:
        s_flight = p[:, 0]
        ax_side.set_xlabel("x [m]")
        z_lo, z_hi = np.inf, -np.inf
    for k, b in enumerate(world.boxes):
        lo, hi = np.asarray(b.min_m), np.asarray(b.max_m)
        ax_top.add_patch(plt.Rectangle(lo[:2], *(hi - lo)[:2], color="tab:brown", alpha=0.4,
                                       label="obstacles" if k == 0 else None))
        xy.append(np.array([lo[:2], hi[:2]]))
    sc = ax_top.scatter(p[ok, 0], p[ok, 1], c=speed[ok], s=4, cmap="viridis", label="flown path")
    ax_top.plot(ref[rok, 0], ref[rok, 1], "--", color="tab:red", lw=1, label="reference")
    # The colourbar and the legend sit beside the top view, whatever size its equal aspect leaves it.
    fig.colorbar(sc, cax=ax_top.inset_axes([1.015, 0.0, 0.018, 1.0]), label="speed [m/s]")
    pts = np.vstack([a for a in xy if len(a)]) if any(len(a) for a in xy) else np.zeros((1, 2))
    pad = 0.05
    ax_top.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
    ax_top.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    ax_top.set_aspect("equal", adjustable="box")
    ax_top.set_anchor("W")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.set_title("Top view", fontsize=10)

    sok = np.isfinite(s_flight) & ok
    ax_side.plot(s_flight[sok], p[sok, 2], color="tab:blue", lw=1.5, label="flown height")
    ax_side.set_ylabel("z [m]")
    ax_side.set_title("Side view (unrolled along the centre line)" if world.has_tunnel else "Side view", fontsize=10)
    s_all = np.concatenate([s_flight[sok], [0.0, world.tunnel_length] if world.has_tunnel else []])
    if len(s_all):
        ax_side.set_xlim(float(np.min(s_all)) - pad, float(np.max(s_all)) + pad)
    if sok.any():
        z_lo, z_hi = min(z_lo, float(np.min(p[sok, 2])) - pad), max(z_hi, float(np.max(p[sok, 2])) + pad)
    if np.isfinite(z_lo) and np.isfinite(z_hi):
        ax_side.set_ylim(z_lo, z_hi)

    if world.has_tunnel and np.isfinite(tel["tunnel_s_m"]).any():
        inside = (tel["tunnel_s_m"] >= 0) & (tel["tunnel_s_m"] <= world.tunnel_length)
        if inside.any():
            ax_t.axvspan(t[inside][0], t[inside][-1], color="0.92", zorder=0, label="inside the tunnel")
    ax_t.plot(t, speed, color="tab:blue", label="speed |v| [m/s]")
    ax_t.plot(t, tel["v_max_m_s"], color="tab:green", lw=1.5, label="v_max(t) [m/s]")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("speed [m/s]")
    ax_d = ax_t.twinx()
    ax_d.plot(t, tel["intensity"], color="tab:orange", alpha=0.5, lw=0.8, label="disturbance d(t) [N]")
    ax_d.plot(t, tel["peak_intensity"], color="tab:red", lw=1.2, label="window peak d_p(t) [N]")
    ax_d.set_ylabel("disturbance intensity [N]")
    if len(t):
        ax_t.set_xlim(float(t[0]), float(t[-1]))
    ax_t.set_ylim(bottom=0.0)
    ax_d.set_ylim(bottom=0.0)

    if hit is not None:
        q = hit["point"]
        ax_top.plot(q[0], q[1], "X", color="red", ms=11, mec="black", mew=0.8, zorder=5, label="collision (contact)")
        if world.has_tunnel and np.all(np.isfinite(q)):
            s_hit = world.project(q).s_m
            ax_side.plot(s_hit, q[2], "X", color="red", ms=11, mec="black", mew=0.8, zorder=5, label="collision")
        ax_t.axvline(hit["t_s"], color="red", ls="--", lw=1.5, label=f"collision (t = {hit['t_s']:.2f} s)")
    elif failed and len(t):
        ax_t.axvline(float(t[-1]), color="red", ls="--", lw=1.5, label="flight ended (failed)")

    ax_top.legend(**dict(_LEGEND, bbox_to_anchor=(1.0, 1.0),
                         bbox_transform=ax_top.transAxes + ScaledTranslation(0.8, 0.0, fig.dpi_scale_trans)))
    ax_side.legend(**_LEGEND)
    h1, l1 = ax_t.get_legend_handles_labels()
    h2, l2 = ax_d.get_legend_handles_labels()
    ax_t.legend(h1 + h2, l1 + l2, **dict(_LEGEND, bbox_to_anchor=(1.07, 1.0)))
    ttl = "Speed, speed limit and disturbance"
    if summary:
        def num(k):
            v = summary.get(k)
            return float("nan") if v is None else v
        ttl += (f"  (avg {num('avg_speed_m_s'):.2f} m/s, max {num('max_speed_m_s'):.2f} m/s, "
                f"avg d {num('avg_disturbance'):.2f} N)")
    ax_t.set_title(ttl, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
