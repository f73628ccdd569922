"""Paper-style figures of a flight: the path in the tunnel from above and from the side, and
speed, v_max and disturbance intensity over time (paper figs. "cloud" and "autoplanning")."""
from __future__ import annotations

import os
from typing import Mapping, Optional

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _tunnel_outline(world):
    L = world.tunnel_length
    s = np.linspace(0.0, L, max(2, int(L / 0.02) + 1))
    c = np.array([world.centerline_point(x) for x in s])
    tan = np.array([world.centerline_tangent(x) for x in s])
    size = np.array([world.cross_section_size(x) for x in s])
    left = np.cross(np.array([0.0, 0.0, 1.0]), tan)
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    return s, c, left, size


def flight_figure(world, tel: Mapping[str, np.ndarray], path: os.PathLike | str, title: str = "",
                  summary: Optional[Mapping] = None) -> None:
    """Write the figure of one flight to ``path`` (PNG)."""
    t = tel["t_s"]
    p = tel["p_true"] if np.isfinite(tel["p_true"]).any() else tel["p_est"]
    v = tel["v_true"] if np.isfinite(tel["v_true"]).any() else tel["v_est"]
    speed = np.linalg.norm(v, axis=1)
    fig = plt.figure(figsize=(11, 8.5), constrained_layout=True)
    gs = fig.add_gridspec(3, 1, height_ratios=[1.2, 1.0, 1.2])
    ax_top, ax_side, ax_t = fig.add_subplot(gs[0]), fig.add_subplot(gs[1]), fig.add_subplot(gs[2])

    if world.has_tunnel:
        s, c, left, size = _tunnel_outline(world)
        for sign in (+1, -1):
            wall = c + sign * 0.5 * size[:, :1] * left
            ax_top.plot(wall[:, 0], wall[:, 1], color="0.35", lw=2)
        floor = c[:, 2] - 0.5 * size[:, 1]
        ceil = c[:, 2] + 0.5 * size[:, 1]
        ax_side.fill_between(s, floor - 0.05, floor, color="0.6")
        ax_side.fill_between(s, ceil, ceil + 0.05, color="0.6")
        ax_side.plot(s, c[:, 2], ":", color="0.5", lw=1, label="centre line")
        s_flight = tel["tunnel_s_m"]
        ax_side.set_xlabel("arc length along the tunnel s [m]")
    else:
        s_flight = p[:, 0]
        ax_side.set_xlabel("x [m]")
    for b in world.boxes:
        lo, hi = np.asarray(b.min_m), np.asarray(b.max_m)
        ax_top.add_patch(plt.Rectangle(lo[:2], *(hi - lo)[:2], color="tab:brown", alpha=0.4))
    ok = np.isfinite(p[:, 0])
    sc = ax_top.scatter(p[ok, 0], p[ok, 1], c=speed[ok], s=4, cmap="viridis", label="flown path")
    ref = tel["p_ref"]
    rok = np.isfinite(ref[:, 0])
    ax_top.plot(ref[rok, 0], ref[rok, 1], "--", color="tab:red", lw=1, label="reference")
    fig.colorbar(sc, ax=ax_top, label="speed [m/s]")
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.set_title("Top view" + (f" — {title}" if title else ""))
    ax_top.legend(loc="upper left", fontsize=8)

    sok = np.isfinite(s_flight)
    ax_side.plot(s_flight[sok], p[sok, 2], color="tab:blue", lw=1.5, label="flown height")
    ax_side.set_ylabel("z [m]")
    ax_side.set_title("Side view (unrolled along the centre line)" if world.has_tunnel else "Side view")
    ax_side.legend(loc="upper left", fontsize=8)

    ax_t.plot(t, speed, color="tab:blue", label="speed |v| [m/s]")
    ax_t.plot(t, tel["v_max_m_s"], color="tab:green", lw=1.5, label="v_max(t) [m/s]")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("speed [m/s]")
    ax_d = ax_t.twinx()
    ax_d.plot(t, tel["intensity"], color="tab:orange", alpha=0.5, lw=0.8, label="disturbance d(t)")
    ax_d.plot(t, tel["peak_intensity"], color="tab:red", lw=1.2, label="window peak d_p(t)")
    ax_d.set_ylabel("disturbance intensity [N]")
    lines = ax_t.get_legend_handles_labels()
    lines2 = ax_d.get_legend_handles_labels()
    ax_t.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", fontsize=8)
    if world.has_tunnel and np.isfinite(tel["tunnel_s_m"]).any():
        inside = (tel["tunnel_s_m"] >= 0) & (tel["tunnel_s_m"] <= world.tunnel_length)
        if inside.any():
            ax_t.axvspan(t[inside][0], t[inside][-1], color="0.9", zorder=0, label="inside the tunnel")
    ttl = "Speed, speed limit and disturbance"
    if summary:
        def num(k):
            v = summary.get(k)
            return float("nan") if v is None else v
        ttl += (f"  (avg {num('avg_speed_m_s'):.2f} m/s, max {num('max_speed_m_s'):.2f} m/s, "
                f"avg d {num('avg_disturbance'):.2f})")
    ax_t.set_title(ttl)
    fig.savefig(path, dpi=110)
    plt.close(fig)
