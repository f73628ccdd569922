"""``python -m dapcf.world {show,probe,generate}``: look at a world and its aerodynamic disturbance.

``probe`` holds a vehicle at hover thrust, level, at a fixed point (no controller, no dynamics)
and evaluates the world's aerodynamic effect every 1 ms. The true disturbance is the simulator's
ground truth: force = R[0,0,ΣΔT_i] + force_W, torque = M_t-torque of ΔT_i + torque_B. As in
AERO.md the vertical force is seen through a 50 ms first-order low-pass before averaging |F_z|.

``show`` draws the world from above and from the side with the disturbance field (RMS force
√(|F̄|² + σ_Fz²): the steady force of a level hovering vehicle plus the spread of the turbulent
vertical force) on a cross-section and along the centre line, to a PNG.

``generate`` writes a tunnel file drawn from a family's distribution (``dapcf.tunnel_generator``,
docs/tunnels.md) with its passability label for the vehicle file in the header comment.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Optional, Sequence

import numpy as np

from . import limits, tunnels
from ._core import AerodynamicEffect, AeroParams, ConfigError, VehicleState, World

LOWPASS_S = 0.05


def _parse_point(text: str) -> np.ndarray:
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) and abs(v) <= 1e4 for v in vals):  # the 10 km site
        raise ConfigError(f"--at: expected X,Y,Z (three numbers), got {limits.shown(text)}")
    return np.array(vals)


def _world_from_args(args: argparse.Namespace) -> World:
    given = [a for a in (args.scene, args.tunnel, args.tunnel_file) if a is not None]
    if len(given) > 1:
        raise ConfigError("give only one of --scene, --tunnel, --tunnel-file")
    if not given:
        return tunnels.make_world(tunnel=args.default_tunnel) if args.default_tunnel else tunnels.make_world(scene="wall-room")
    return tunnels.make_world(tunnel=args.tunnel, tunnel_file=args.tunnel_file, scene=args.scene)


def _vehicle(name: Optional[str]):
    from .vehicles import DEFAULT_VEHICLE, load_vehicle

    return load_vehicle(name or DEFAULT_VEHICLE)


def probe(world: World, at: np.ndarray, seconds: float = 10.0, seed: int = 0, vehicle=None,
          aero: Optional[AeroParams] = None, dt: float = 1e-3) -> dict:
    """The hover probe; returns the JSON mapping."""
    # At most an hour: the probe records every 1 ms step (3.6e6 samples, ~200 MB of wrenches).
    if not (0.0 < seconds <= 3600.0):
        raise ConfigError(f"--seconds: must be in (0, 3600], got {limits.shown(seconds)}")
    vp = vehicle if vehicle is not None else _vehicle(None)
    fx = AerodynamicEffect(world, vp, aero if aero is not None else AeroParams())
    fx.reset(int(seed))
    state = VehicleState.hover(np.asarray(at, dtype=float), vp.mass_kg * vp.gravity_m_s2 / 4.0)
    if world.signed_distance(state.p_W) <= 0.0:
        raise ConfigError(f"--at: point {tuple(at)} is not in free space")
    steps = max(1, int(round(seconds / dt)))
    rec = fx.sample_wrench(state, steps, dt)
    f = np.asarray(rec["force_W"])
    tau = np.asarray(rec["torque_B"])
    alpha = 1.0 - math.exp(-dt / LOWPASS_S)
    ff = np.empty_like(f)
    tf = np.empty_like(tau)
    ff[0], tf[0] = f[0], tau[0]
    for k in range(1, steps):  # first-order low-pass, 50 ms
        ff[k] = ff[k - 1] + alpha * (f[k] - ff[k - 1])
        tf[k] = tf[k - 1] + alpha * (tau[k] - tf[k - 1])
    return {
        "world": world.name,
        "at": [float(x) for x in at],
        "seconds": steps * dt,
        "seed": int(seed),
        "force_mean_N": [float(x) for x in f.mean(axis=0)],
        "mean_abs_force_z_N": float(np.abs(ff[:, 2]).mean()),
        "torque_mean_Nm": [float(x) for x in tau.mean(axis=0)],
        "mean_norm_torque_Nm": float(np.linalg.norm(tf, axis=1).mean()),
    }


def _field(fx: AerodynamicEffect, world: World, pts: np.ndarray, thrust: float, v=(0.0, 0.0, 0.0)) -> np.ndarray:
    """RMS disturbance force at points (NaN outside free space)."""
    shape = pts.shape[:-1]
    flat = np.ascontiguousarray(pts.reshape(-1, 3))
    free = world.signed_distance_batch(flat) > 0.0
    out = np.full(flat.shape[0], np.nan)
    if free.any():
        res = fx.steady_field(np.ascontiguousarray(flat[free]), thrust, np.asarray(v, dtype=float))
        fz = np.linalg.norm(np.asarray(res["force_W"]), axis=1)
        out[free] = np.sqrt(fz ** 2 + np.asarray(res["sigma_fz_N"]) ** 2)
    return out.reshape(shape)


def show(world: World, out: str, speed: float = 0.0, vehicle=None) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vp = vehicle if vehicle is not None else _vehicle(None)
    thrust = vp.mass_kg * vp.gravity_m_s2 / 4.0
    fx = AerodynamicEffect(world, vp, AeroParams())
    fig, axes = plt.subplots(2, 2, figsize=(14, 9.5), constrained_layout=True)
    (ax_top, ax_side), (ax_cs, ax_line) = axes
    b = world.bounds
    vmax = None  # the shared scale is set from the drawn values once all panels exist
    cmap = plt.get_cmap("viridis").with_extremes(bad="#d9d9d9")
    fields = []  # every drawn field, for the one shared colour scale
    summary = {"world": world.name, "png": out}
    if world.has_tunnel:
        L = world.tunnel_length
        s = np.linspace(0.0, L, 121)
        c = world.centerline_batch(s)
        sizes = np.array([world.cross_section_size(x) for x in s])
        tang = np.array([world.centerline_tangent(x) for x in s])
        lat = np.stack([-tang[:, 1], tang[:, 0], np.zeros_like(s)], axis=1)
        lat /= np.linalg.norm(lat, axis=1, keepdims=True)
        floor = c - 0.5 * sizes[:, 1:2] * np.array([0.0, 0.0, 1.0])
        # Top view at mid-height of the entry cross-section (z of the centre line).
        pad = 0.4
        xs = np.linspace(b.min_m[0] - pad, b.max_m[0] + pad, 160)
        ys = np.linspace(b.min_m[1] - pad, b.max_m[1] + pad, 120)
        X, Y = np.meshgrid(xs, ys)
        z0 = float(c[0, 2])
        F = _field(fx, world, np.stack([X, Y, np.full_like(X, z0)], axis=-1), thrust)
        im = ax_top.pcolormesh(X, Y, F, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_top.collections[-1], F))
        for sign in (-1, 1):
            wall = floor + sign * 0.5 * sizes[:, 0:1] * lat
            ax_top.plot(wall[:, 0], wall[:, 1], "k-", lw=2)
        ax_top.plot(c[:, 0], c[:, 1], "--", color="tab:red", lw=1, label="centre line")
        ax_top.annotate("entry", c[0, :2], color="k", fontsize=9, xytext=(-30, 8), textcoords="offset points")
        ax_top.annotate("exit", c[-1, :2], color="k", fontsize=9, xytext=(5, 8), textcoords="offset points")
        ax_top.set_title(f"Top view at z = {z0:.2f} m (hover)")
        ax_top.set_xlabel("x [m]")
        ax_top.set_ylabel("y [m]")
        ax_top.set_aspect("equal")
        ax_top.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), fontsize=8, frameon=False)
        # Side view: unrolled along the centre line (s, height above the floor), lateral 0.
        hmax = float(sizes[:, 1].max())
        S, H = np.meshgrid(s, np.linspace(-0.1, hmax + 0.1, 90))
        fl = world.centerline_batch(S.ravel()) - np.outer(
            0.5 * np.array([world.cross_section_size(x)[1] for x in S.ravel()]), [0, 0, 1])
        P = fl + np.outer(H.ravel(), [0, 0, 1])
        Fs = _field(fx, world, P.reshape(S.shape + (3,)), thrust)
        ax_side.pcolormesh(S, H, Fs, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_side.collections[-1], Fs))
        ax_side.plot(s, np.zeros_like(s), "k-", lw=2)
        ax_side.plot(s, sizes[:, 1], "k-", lw=2)
        ax_side.set_title("Side view along the centre line (hover)")
        ax_side.set_xlabel("arc length s along the centre line [m]")
        ax_side.set_ylabel("height above the tunnel floor [m]")
        # Cross-section at mid-length.
        sm = 0.5 * L
        w, h = world.cross_section_size(sm)
        cm = world.centerline_point(sm)
        t = world.centerline_tangent(sm)
        lm = np.array([-t[1], t[0], 0.0]) / max(1e-9, math.hypot(t[0], t[1]))
        Lg, Hg = np.meshgrid(np.linspace(-0.5 * w - 0.05, 0.5 * w + 0.05, 80), np.linspace(-0.05, h + 0.05, 80))
        base = cm - np.array([0, 0, 0.5 * h])
        P = base + Lg[..., None] * lm + Hg[..., None] * np.array([0, 0, 1.0])
        Fc = _field(fx, world, P, thrust)
        ax_cs.pcolormesh(Lg, Hg, Fc, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_cs.collections[-1], Fc))
        ax_cs.add_patch(plt.Rectangle((-0.5 * w, 0), w, h, fill=False, lw=2, ec="k"))
        ax_cs.set_title(f"Cross-section at s = {sm:.2f} m (looking along the tunnel)")
        ax_cs.set_xlabel("lateral offset, + = left [m]")
        ax_cs.set_ylabel("height above the floor [m]")
        ax_cs.set_aspect("equal")
        # Along the centre line.
        centre = c
        for v, style in ((0.0, "-"), (max(speed, 0.0) or 0.6, "--"), (1.0, ":")):
            vel = tang * v
            vals = []
            for k in range(len(s)):
                r = fx.steady_field(np.ascontiguousarray(centre[k:k + 1]), thrust, vel[k])
                fz = np.linalg.norm(np.asarray(r["force_W"])[0])
                vals.append(math.sqrt(fz ** 2 + float(np.asarray(r["sigma_fz_N"])[0]) ** 2))
            ax_line.plot(s, vals, style, label=f"at {v:.1f} m/s along the line")
        ax_line.set_xlabel("arc length s [m]")
        summary["length_m"] = L
    else:
        pad = 0.3
        xs = np.linspace(b.min_m[0] - pad, b.max_m[0] + pad, 160)
        ys = np.linspace(b.min_m[1] - pad, b.max_m[1] + pad, 120)
        X, Y = np.meshgrid(xs, ys)
        zt = 0.6
        F = _field(fx, world, np.stack([X, Y, np.full_like(X, zt)], axis=-1), thrust)
        im = ax_top.pcolormesh(X, Y, F, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_top.collections[-1], F))
        for bx in world.boxes:
            ax_top.add_patch(plt.Rectangle(tuple(bx.min_m[:2]), *(bx.max_m[:2] - bx.min_m[:2]), fill=False, ec="k", lw=2))
        for fan in world.fans:
            ax_top.annotate("fan", fan.position_m[:2], xytext=(fan.position_m[:2] + 0.6 * fan.axis[:2]),
                            arrowprops=dict(arrowstyle="<-", color="r"), color="r")
        ax_top.set_title(f"Top view at z = {zt:.2f} m (hover)")
        ax_top.set_xlabel("x [m]")
        ax_top.set_ylabel("y [m]")
        ax_top.set_aspect("equal")
        zmax = max(1.3, float(b.max_m[2]) + 0.1)
        Yg, Zg = np.meshgrid(ys, np.linspace(-0.05, zmax, 100))
        Fs = _field(fx, world, np.stack([np.zeros_like(Yg), Yg, Zg], axis=-1), thrust)
        ax_side.pcolormesh(Yg, Zg, Fs, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_side.collections[-1], Fs))
        ax_side.set_title("Side view: plane x = 0 (hover)")
        ax_side.set_xlabel("y [m]")
        ax_side.set_ylabel("z [m]")
        Xg, Zg2 = np.meshgrid(xs, np.linspace(-0.05, zmax, 100))
        Fc = _field(fx, world, np.stack([Xg, np.full_like(Xg, 0.3), Zg2], axis=-1), thrust)
        ax_cs.pcolormesh(Xg, Zg2, Fc, cmap=cmap, vmin=0, vmax=vmax, shading="auto")
        fields.append((ax_cs.collections[-1], Fc))
        ax_cs.set_title("Section: plane y = 0.3 m (hover)")
        ax_cs.set_xlabel("x [m]")
        ax_cs.set_ylabel("z [m]")
        zs = np.linspace(0.08, zmax - 0.1, 100)
        pts = np.stack([np.zeros_like(zs), np.full_like(zs, 0.3), zs], axis=1)
        ax_line.plot(zs, _field(fx, world, pts, thrust), "-", label="hover at (0, 0.3, z)")
        ax_line.set_xlabel("height z [m] at x = 0, y = 0.3 m")
    ax_line.set_ylabel("RMS disturbance force [N]")
    ax_line.set_title("Disturbance magnitude along the line")
    ax_line.grid(True, alpha=0.3)
    ax_line.legend(fontsize=8, loc="best")
    # One colour scale for the three maps, up to the 99th percentile of what they show (a fixed
    # 3 N cap saturated whole panels of the curved tunnel); larger values are the arrow's extension.
    drawn = np.concatenate([np.ravel(F[np.isfinite(F)]) for _, F in fields])
    vmax = float(np.percentile(drawn, 99.0)) if drawn.size else 1.0
    for mesh, _ in fields:
        mesh.set_clim(0.0, vmax)
    cb = fig.colorbar(im, ax=[ax_top, ax_side, ax_cs], shrink=0.9, extend="max" if drawn.max() > vmax else "neither")
    cb.set_label("RMS disturbance force [N]")
    summary["colour_max_N"] = vmax
    summary["field_max_N"] = float(drawn.max()) if drawn.size else 0.0
    summary["clipped_fraction"] = float(np.mean(drawn > vmax)) if drawn.size else 0.0
    fig.suptitle(f"World '{world.name}': near-wall aerodynamic disturbance on a level vehicle at hover thrust\n"
                 "colour = RMS force √(|F̄|² + σ_Fz²): steady ground/ceiling/wall force plus turbulent spread; grey = solid",
                 fontsize=12)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return summary


def _add_world_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("world (one of)")
    g.add_argument("--scene", help=f"scene preset or file ({', '.join(tunnels.scene_names())})")
    g.add_argument("--tunnel", help=f"tunnel preset ({', '.join(tunnels.tunnel_names())})")
    g.add_argument("--tunnel-file", help="tunnel YAML file")
    p.add_argument("--vehicle", help="vehicle preset or file")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _parse_seed(text: Optional[str]) -> int:
    if text is None:
        raise ConfigError("--seed: required (an integer >= 0)")
    try:
        seed = int(text)
    except ValueError:
        raise ConfigError(f"--seed: expected an integer >= 0, got {limits.shown(text)}") from None
    if not 0 <= seed < 2 ** 63:
        raise ConfigError(f"--seed: must be in [0, 2^63), got {seed}")
    return seed


def generate_main(args: argparse.Namespace) -> int:
    """``generate``: draw, write and report one tunnel; bad input is one line on stderr, exit 2."""
    from . import tunnel_generator as tg

    try:
        if args.family is None:
            raise ConfigError(f"--family: required (one of {', '.join(tg.FAMILIES)})")
        if args.family not in tg.FAMILIES:
            raise ConfigError(f"--family: unknown family '{args.family}' (families: {', '.join(tg.FAMILIES)})")
        seed = _parse_seed(args.seed)
        if not args.out:
            raise ConfigError("--out: required (the tunnel YAML file to write)")
        gen = tg.generate(args.family, seed, args.vehicle)
        try:
            tg.write(gen, args.out)
        except OSError as e:
            raise ConfigError(f"--out: cannot write '{args.out}': {e.strerror or e}") from None
    except (ConfigError, ValueError) as e:
        print(limits.one_line(f"dapcf.world: {e}"), file=sys.stderr)
        return 2
    lab = gen.label
    if args.json:
        print(json.dumps({"family": gen.family, "seed": gen.seed, "out": str(args.out), "vehicle": gen.vehicle,
                          "name": gen.data["name"], "length_m": round(gen.length_m, 6)} | lab.to_dict()))
    else:
        print(f"wrote {args.out}: {gen.family} seed {gen.seed}, {gen.length_m:.2f} m, "
              f"{'passable' if lab.passable else 'NOT passable'} for {gen.vehicle} (min free width "
              f"{lab.min_free_width_m:.3f} m of {lab.needed_width_m:.3f}, height {lab.min_free_height_m:.3f} m of "
              f"{lab.needed_height_m:.3f}, tightest at s = {lab.s_of_min_m:.2f} m)")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = limits.ArgumentParser(prog="python -m dapcf.world", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sp = sub.add_parser("show", help="draw a tunnel or room with its disturbance field to PNG")
    _add_world_args(sp)
    sp.add_argument("--out", default="world.png", help="PNG file (default world.png)")
    sp.add_argument("--speed", type=float, default=0.6, help="extra centre-line speed curve [m/s]")
    pp = sub.add_parser("probe", help="disturbance on a vehicle hovering at a point")
    _add_world_args(pp)
    pp.add_argument("--at", required=True, help="X,Y,Z hover point [m]")
    pp.add_argument("--seconds", type=float, default=10.0, help="probe duration (default 10 s)")
    pp.add_argument("--seed", default="0", help="integer >= 0 (default 0)")
    gp = sub.add_parser("generate", help="write a tunnel file drawn from a family, labelled passable or not",
                        description="Write a tunnel YAML drawn from a family's distribution (docs/tunnels.md), "
                                    "its header saying whether the vehicle's collision body passes.")
    gp.add_argument("--family", help="contraction, bend, hump, slope, side-opening, box or mixed")
    gp.add_argument("--seed", help="integer >= 0; the same family, seed and vehicle give the same file")
    gp.add_argument("--out", help="tunnel YAML file to write")
    gp.add_argument("--vehicle", help="vehicle preset or file the label is for (default dapcf-250)")
    gp.add_argument("--json", action="store_true", help="print one JSON object with the label")
    args = ap.parse_args(argv)
    if args.cmd == "generate":
        return generate_main(args)
    try:
        args.default_tunnel = "sloped" if args.cmd == "show" else None
        world = _world_from_args(args)
        vp = _vehicle(args.vehicle)
        if args.cmd == "probe":
            res = probe(world, _parse_point(args.at), args.seconds, _parse_seed(args.seed), vp)
            if args.json:
                print(json.dumps(res))
            else:
                print(f"world {res['world']}, hover at {res['at']} for {res['seconds']:.1f} s (seed {res['seed']})")
                print(f"  mean |F_z| (50 ms low-pass): {res['mean_abs_force_z_N']:.3f} N")
                print("  mean force  [N]:   " + " ".join(f"{x:+.4f}" for x in res["force_mean_N"]))
                print("  mean torque [N·m]: " + " ".join(f"{x:+.5f}" for x in res["torque_mean_Nm"]))
                print(f"  mean |torque| (50 ms low-pass): {res['mean_norm_torque_Nm']:.4f} N·m")
        else:
            if not 0.0 <= args.speed <= 50.0:  # SpeedSchedulerParams.v_nom_m_s's range
                raise ConfigError(f"--speed: must be in [0, 50] m/s, got {limits.shown(args.speed)}")
            res = show(world, args.out, args.speed, vp)
            print(json.dumps(res) if args.json else f"wrote {res['png']}")
    except (ConfigError, ValueError, OSError) as e:
        print(limits.one_line(f"dapcf.world: {e}"), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
