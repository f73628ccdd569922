"""Generated tunnel families with a passability label (``python -m dapcf.world generate``).

A generated tunnel is a ``TunnelSpec`` mapping (the fields of ``configs/tunnels/*.yaml``) drawn
from one family's distribution by a numpy ``Generator`` seeded with ``[seed, crc32(family)]``:
the same family, seed and vehicle file give the same file, byte for byte. The draw is repeated
(from the same stream) until ``TunnelSpec.validate()`` and ``World`` accept it, so each
distribution below is conditioned on validity (only bends with a large net turn are ever
redrawn: their return leg may curl behind the entry face).

Notation: ``nw = 2 collision_radius_m`` and ``nh = collision_height_m`` are the free width and
height the vehicle's collision body needs (0.39 m and 0.12 m for dapcf-250); ``U[a, b]`` is
uniform; every tunnel starts at the origin, level, heading +x (unless a box segment sets the
heading, see ``mixed``); lengths in metres, angles in degrees. Values are rounded to 0.1 mm and
0.0001°, and the label is computed from the rounded file.

Section of every family: width ``w0 ~ U[max(0.6, nw + 0.2), max(0.9, nw + 0.5)]``, height
``h0 ~ U[max(0.5, nh + 0.3), max(0.9, nh + 0.7)]``; a level lead-in ``U[0.8, 1.5]`` before the
family's segment and a level lead-out ``U[0.8, 1.5]`` after it.

- ``contraction``: on a straight, the width tapers linearly from ``w0`` to ``nw + 2c`` over
  ``U[0.3, 1.0]``, stays there for ``U[0.3, 2.0]`` and widens back to ``w0`` over
  ``U[0.3, 1.0]``; the clearance a side ``c ~ U[0.04, min(0.10, (w0 - nw - 0.06) / 2)]``
  (down to the vehicle's width plus 2 x 4 cm). Height ``h0`` throughout. Always passable.
- ``bend``: 1-3 horizontal arcs (count uniform), total turn ``A ~ U[30, 180]``, each arc
  ``10 + (A - 10 n)`` times a flat Dirichlet share, turning left or right with probability 1/2, centre-line
  radius ``U[1.0, 2.5]`` each, straights ``U[0.3, 1.0]`` between arcs. Free width = section
  width (the body is round seen from above). Always passable.
- ``hump``: floor and ceiling climb together at ``U[5, 20]``° over ``U[0.6, 2.0]`` (along the
  slope), a level top ``U[0, 1.2]`` (left out below 0.1), then descend at ``U[5, 20]``° back to
  the level they started from. Sloped pieces keep the height ``h0`` perpendicular to the floor.
- ``slope``: 1-3 sloped pieces, each ``U[4, 20]``° up or down (probability 1/2; a piece that
  would take the floor below the entry level, where the ground plane is, climbs instead), length
  ``U[0.6, 2.0]``, with a level straight ``U[0.3, 1.0]`` between two pieces with probability 1/2.
- ``side-opening``: 1-2 openings in a side wall (side uniform), each ``U[0.4, 1.0]`` long,
  ``U[0.3, 1.0]`` apart (0.2 of straight before the first and after the last), bottom
  ``U[0, 0.25] h0`` above the floor, top ``bottom + U[0.5, 1.0] (h0 - bottom)``; behind each, a
  fan ``U[0.05, 0.4]`` outside the wall at the opening's centre blows horizontally across the
  tunnel at ``U[1, 4]`` m/s, diameter ``min(0.5, U[0.6, 1.0] min(opening length, height))``.
- ``box``: 1-2 groups of axis-aligned boxes on a straight along +x, each group ``U[0.1, 0.6]``
  long, groups ``U[nw + 0.3, nw + 1.0]`` apart (0.5 of straight before the first and after the
  last), of a kind uniform in ``wall`` (one side wall, full height), ``slot`` (both side walls,
  the gap at a lateral position split ``U[0.2, 0.8]``), ``floor`` / ``ceiling`` (full width),
  ``corner`` (on the floor against one wall: a gap beside it and one above it). Each group is
  passable with probability 0.6: its gap (for ``corner`` the gap of one way through, chosen
  uniformly; the other is blocked) is ``need + 2c``, ``c ~ U[0.04, min(0.12, (room - 0.05 -
  need) / 2)]``; otherwise every gap is ``max(0.03, need - U[0.02, 0.15])``, where ``need`` is
  ``nw`` across and ``nh`` up, ``room`` the section's width or height. Boxes reach 0.05 into
  the walls, floor or ceiling they touch.
- ``mixed``: 2-4 segments (count uniform), each of a kind uniform among the six above with at
  most one ``box`` segment and the bends' total turn at most 180° (a bend takes ``U[30, rest]``
  of what is left; no bend once fewer than 30° are left), joined by level straights
  ``U[0.5, 1.0]``; no segment is added once the centre line is 10 m long. The entry heading is
  set so that the box segment, if any, runs along +x (boxes are axis-aligned).

Passability label (:func:`passability`, for any tunnel file, not only generated ones): along
the centre line, at every 1 cm and at every breakpoint (profile points, piece ends, box edges),
the free section is the width x height rectangle minus the boxes' cross-sections; the best free
rectangle is the one leaving the largest ``min(width - nw, height - nh)``, and its width and
height are the free width and height there. The collision body (``sim/collision.cpp``) is a
cylinder about body z, so a level vehicle shows a ``nw`` x ``nh`` rectangle in any section,
and in a bend it needs exactly the section width (a disc of radius ``r`` fits an annulus of
width ``2r``). On a sloped piece of pitch ``θ`` the section's height is perpendicular to the
floor, and a level body needs ``nh cos θ + nw sin θ`` of it: the free height reported there is
the height of the tallest level body of the vehicle's radius that fits,
``(height - nw sin θ) / cos θ``, taking the steepest piece within ``r`` of ``s``. A box counts
over its length plus ``r`` before and after it (the body's reach along the tunnel: exact for one
box or boxes more than ``2r`` apart, conservative otherwise; boxes on arcs and boxes not aligned
with the section are taken by their bounding rectangle in the section, also conservative). Side
openings are not counted as free width. ``passable`` is: free width >= ``nw`` and free height
>= ``nh`` everywhere; ``s_of_min_m`` is the middle of the first stretch where the margin is
smallest. The label is for a level body; a vehicle tilted by ``φ`` needs about ``2r cos φ +
nh sin φ`` across (+9 mm at 5°).
"""
from __future__ import annotations

import functools
import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
import yaml

from . import config, tunnels
from ._core import ConfigError, TunnelPiece, TunnelSpec, VehicleParams, World

FAMILIES = ("contraction", "bend", "hump", "slope", "side-opening", "box", "mixed")
DISTRIBUTION_VERSION = 1
MIN_CLEARANCE_M = 0.04        # passable narrowings and gaps leave at least this much a side
MAX_TURN_DEG = 180.0
MIN_ARC_DEG = 10.0
MAX_ATTEMPTS = 200
SAMPLE_STEP_M = 0.01
BOX_KINDS = ("wall", "slot", "floor", "ceiling", "corner")
_BOX_INTO_WALL_M = 0.05
_MIXED_MAX_LENGTH_M = 10.0

PathLike = Union[str, os.PathLike]
_PIECE_DEFAULTS = config.to_dict(TunnelPiece())
_TUNNEL_DEFAULTS = config.to_dict(TunnelSpec())


# ----------------------------------------------------------------------------------------------
# The label
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Passability:
    """Whether a tunnel lets the vehicle's collision body through (see the module docstring)."""
    min_free_width_m: float
    min_free_height_m: float
    needed_width_m: float
    needed_height_m: float
    passable: bool
    s_of_min_m: float

    def to_dict(self) -> dict:
        return asdict(self)


@functools.lru_cache(maxsize=8)
def _load_vehicle(path: str, mtime_ns: int) -> VehicleParams:
    from .vehicles import load_vehicle

    return load_vehicle(path)


def _vehicle(vehicle: Union[None, PathLike, VehicleParams]) -> VehicleParams:
    """Vehicle params from params, a preset or a file (files read once while unchanged)."""
    from .vehicles import DEFAULT_VEHICLE, vehicle_file

    if isinstance(vehicle, VehicleParams):
        return vehicle
    path = vehicle_file(DEFAULT_VEHICLE if vehicle is None else vehicle)
    try:
        mtime = path.stat().st_mtime_ns
    except OSError:
        mtime = -1  # load_vehicle names the missing file
    return _load_vehicle(str(path), mtime)


def _with_defaults(data: Mapping[str, Any]) -> dict:
    """A tunnel mapping with the C++ defaults of every missing field (no validation)."""
    full = {**_TUNNEL_DEFAULTS, **data}
    full["pieces"] = [{**_PIECE_DEFAULTS, **p} for p in full["pieces"]]
    return full


def _tunnel_dict(tunnel: Union[TunnelSpec, Mapping[str, Any], PathLike]) -> dict:
    """Every field of a validated spec (defaults filled in), as plain Python values."""
    if isinstance(tunnel, TunnelSpec):
        spec = tunnel
        spec.validate()
    elif isinstance(tunnel, Mapping):
        spec = tunnels.tunnel_from_mapping(tunnel)
    else:
        spec = tunnels.load_tunnel(tunnel)
    return config.to_dict(spec)


class Centerline:
    """The floor centre line of a (validated, fully filled-in) tunnel mapping, built as the C++
    world builds it: frames (floor point, tangent, lateral = left, up) along the arc length."""

    def __init__(self, data: Mapping[str, Any]):
        pos = np.asarray(data["entry_m"], dtype=float).copy()
        psi = math.radians(float(data["heading_deg"]))
        s = 0.0
        self.pieces: list[dict] = []
        for p in data["pieces"]:
            kind = p["kind"]
            pc: dict[str, Any] = {"kind": kind, "s0": s, "start": pos.copy(), "psi0": psi}
            if kind == "arc":
                r = float(p["radius_m"])
                alpha = math.radians(float(p["angle_deg"]))
                sig = 1.0 if p["turn"] == "left" else -1.0
                c = np.array([pos[0] - sig * r * math.sin(psi), pos[1] + sig * r * math.cos(psi)])
                phi0 = psi - sig * 0.5 * math.pi
                pc.update(r=r, alpha=alpha, sig=sig, c=c, phi0=phi0, len=r * alpha, pitch=0.0)
                ang = phi0 + sig * alpha
                pos = np.array([c[0] + r * math.cos(ang), c[1] + r * math.sin(ang), pos[2]])
                psi += sig * alpha
            else:
                length = float(p["length_m"])
                pitch = 0.0
                if kind == "sloped":
                    rise = float(p["rise_m"])
                    pitch = math.asin(rise / length) if rise != 0.0 else math.radians(float(p["pitch_deg"]))
                t = np.array([math.cos(psi) * math.cos(pitch), math.sin(psi) * math.cos(pitch), math.sin(pitch)])
                lat = np.array([-math.sin(psi), math.cos(psi), 0.0])
                up = np.array([-math.sin(pitch) * math.cos(psi), -math.sin(pitch) * math.sin(psi), math.cos(pitch)])
                pc.update(len=length, pitch=pitch, t=t, lat=lat, up=up)  # up = t x lat
                pos = pos + length * t
            s += pc["len"]
            self.pieces.append(pc)
        self.length = s

    def piece_index(self, s: float) -> int:
        k = 0
        while k + 1 < len(self.pieces) and s > self.pieces[k]["s0"] + self.pieces[k]["len"]:
            k += 1
        return k

    def frame(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(floor point, tangent, lateral, up) at arc length s."""
        pc = self.pieces[self.piece_index(s)]
        a = s - pc["s0"]
        if pc["kind"] != "arc":
            return pc["start"] + a * pc["t"], pc["t"], pc["lat"], pc["up"]
        phi = min(max(a / pc["r"], 0.0), pc["alpha"])
        ang = pc["phi0"] + pc["sig"] * phi
        hd = pc["psi0"] + pc["sig"] * phi
        t = np.array([math.cos(hd), math.sin(hd), 0.0])
        lat = np.array([-math.sin(hd), math.cos(hd), 0.0])
        p = np.array([pc["c"][0] + pc["r"] * math.cos(ang), pc["c"][1] + pc["r"] * math.sin(ang), pc["start"][2]])
        return p + (a - pc["r"] * phi) * t, t, lat, np.array([0.0, 0.0, 1.0])

    def point(self, s: float, lateral: float, height: float) -> np.ndarray:
        p, _, lat, up = self.frame(s)
        return p + lateral * lat + height * up

    def _to_piece(self, k: int, pts: np.ndarray) -> np.ndarray:
        """(s, lateral, height) of points in piece k's frame (unclamped)."""
        pc = self.pieces[k]
        if pc["kind"] != "arc":
            q = pts - pc["start"]
            return np.stack([pc["s0"] + q @ pc["t"], q @ pc["lat"], q @ pc["up"]], axis=1)
        d = pts[:, :2] - pc["c"]
        phi = pc["sig"] * (np.arctan2(d[:, 1], d[:, 0]) - pc["phi0"])
        phi = 0.5 * pc["alpha"] + (phi - 0.5 * pc["alpha"] + math.pi) % (2.0 * math.pi) - math.pi
        rho = np.hypot(d[:, 0], d[:, 1])
        return np.stack([pc["s0"] + pc["r"] * phi, pc["sig"] * (pc["r"] - rho), pts[:, 2] - pc["start"][2]], axis=1)

    def nearest_piece(self, p: np.ndarray) -> int:
        best, best_d = 0, math.inf
        for k, pc in enumerate(self.pieces):
            slh = self._to_piece(k, p[None, :])[0]
            a = min(max(slh[0] - pc["s0"], 0.0), pc["len"])
            foot = self.point(pc["s0"] + a, 0.0, 0.0) if pc["kind"] == "arc" else pc["start"] + a * pc["t"]
            d = float(np.linalg.norm(p - foot))
            if d < best_d:
                best, best_d = k, d
        return best

    def box_in_section(self, lo: Sequence[float], hi: Sequence[float]) -> tuple[float, float, float, float, float, float]:
        """(s0, s1, l0, l1, u0, u1): a box's extent in the frame of the piece holding its centre.

        Exact for a box aligned with a straight or sloped piece (a linear map of its corners);
        for others the bounding rectangle of its corners and edge points."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        k = self.nearest_piece(0.5 * (lo + hi))
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        if self.pieces[k]["kind"] == "arc":
            f = np.linspace(0.0, 1.0, 33)[:, None]
            edges = [corners[i] + f * (corners[j] - corners[i]) for i in range(8) for j in range(i + 1, 8)
                     if np.count_nonzero(corners[i] != corners[j]) == 1]
            corners = np.concatenate(edges)
        slh = self._to_piece(k, corners)
        return (float(slh[:, 0].min()), float(slh[:, 0].max()), float(slh[:, 1].min()), float(slh[:, 1].max()),
                float(slh[:, 2].min()), float(slh[:, 2].max()))


def _profile_arrays(data: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    prof = data["profile"]
    if not prof:
        return np.array([0.0]), np.array([float(data["width_m"])]), np.array([float(data["height_m"])])
    return (np.array([p["s_m"] for p in prof], dtype=float), np.array([p["width_m"] for p in prof], dtype=float),
            np.array([p["height_m"] for p in prof], dtype=float))


def _best_gap(w: float, h: float, rects: Sequence[tuple[float, float, float, float]], nw: float, nh: float,
              rise: float, cos_t: float) -> tuple[float, float]:
    """Free (width, level-body height) of the best free rectangle of the w x h section minus rects
    ((l0, l1, u0, u1) in section coordinates), the one with the largest min(width - nw, height - nh).
    Some best rectangle has its sides on section or box edges, so those are the candidates."""
    clipped = []
    for l0, l1, u0, u1 in rects:
        a0, a1 = max(l0, -0.5 * w), min(l1, 0.5 * w)
        b0, b1 = max(u0, 0.0), min(u1, h)
        if a1 > a0 and b1 > b0:
            clipped.append((a0, a1, b0, b1))
    xs = sorted({-0.5 * w, 0.5 * w, *(x for r in clipped for x in r[:2])})
    ys = sorted({0.0, h, *(y for r in clipped for y in r[2:])})
    best = (-math.inf, 0.0, 0.0, 0.0)
    eps = 1e-12
    for i, x1 in enumerate(xs):
        for x2 in xs[i + 1:]:
            cols = [r for r in clipped if x1 < r[1] - eps and r[0] < x2 - eps]
            for j, y1 in enumerate(ys):
                for y2 in ys[j + 1:]:
                    if any(y1 < r[3] - eps and r[2] < y2 - eps for r in cols):
                        break  # taller rectangles from y1 meet the same box
                    fw, fh = x2 - x1, (y2 - y1 - rise) / cos_t
                    score = min(fw - nw, fh - nh)
                    if score > best[0] + 1e-12 or (abs(score - best[0]) <= 1e-12 and fw * fh > best[1] * best[2]):
                        best = (score, fw, fh, 0.0)
    return best[1], best[2]


def passability(tunnel: Union[TunnelSpec, Mapping[str, Any], PathLike],
                vehicle: Union[None, PathLike, VehicleParams] = None) -> Passability:
    """The passability label of a tunnel (spec, mapping or file) for a vehicle (params, preset
    or file; default dapcf-250). The rule is in the module docstring."""
    return _label(_tunnel_dict(tunnel), _vehicle(vehicle))


def _label(data: Mapping[str, Any], vp: VehicleParams) -> Passability:
    r = float(vp.collision_radius_m)
    nw, nh = 2.0 * r, float(vp.collision_height_m)
    cl = Centerline(data)
    L = cl.length
    ps, pw, ph = _profile_arrays(data)
    boxes = []
    for b in data["boxes"]:
        s0, s1, l0, l1, u0, u1 = cl.box_in_section(b["min_m"], b["max_m"])
        if s1 < -r or s0 > L + r:
            continue
        boxes.append((s0 - r, s1 + r, (l0, l1, u0, u1)))
    breaks = [0.0, L, *ps]
    for pc in cl.pieces:
        breaks += [pc["s0"], pc["s0"] + pc["len"], pc["s0"] - r, pc["s0"] + pc["len"] + r]
    for a, b, _ in boxes:
        breaks += [a, b, a + 0.5 * (b - a)]
    n = max(2, int(math.ceil(L / SAMPLE_STEP_M)) + 1)
    s = np.unique(np.clip(np.concatenate([np.linspace(0.0, L, n), np.asarray(breaks, dtype=float)]), 0.0, L))
    w = np.interp(s, ps, pw)
    h = np.interp(s, ps, ph)
    theta = np.zeros_like(s)
    for pc in cl.pieces:  # the steepest piece the body reaches (within r along s)
        if pc["pitch"] != 0.0:
            near = (s + r >= pc["s0"]) & (s - r <= pc["s0"] + pc["len"])
            theta[near] = np.maximum(theta[near], abs(pc["pitch"]))
    rise, cos_t = nw * np.sin(theta), np.cos(theta)
    fw = w.copy()
    fh = (h - rise) / cos_t
    if boxes:  # samples a box reaches: one best-gap search per distinct (boxes, w, h, pitch)
        inside = np.array([(s >= a) & (s <= b) for a, b, _ in boxes])
        idx = np.flatnonzero(inside.any(axis=0))
        code = (inside[:, idx].T * (2.0 ** np.arange(len(boxes)))).sum(axis=1)
        keys = np.stack([code, np.round(w[idx], 9), np.round(h[idx], 9), np.round(theta[idx], 12)], axis=1)
        uniq, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        for u, i in enumerate(idx[first]):
            act = np.flatnonzero(inside[:, i])
            gw, gh = _best_gap(float(w[i]), float(h[i]), [boxes[k][2] for k in act], nw, nh, float(rise[i]),
                               float(cos_t[i]))
            sel = idx[inverse.ravel() == u]
            fw[sel], fh[sel] = gw, gh
    score = np.minimum(fw - nw, fh - nh)
    m = float(score.min())
    at = np.flatnonzero(score <= m + 1e-9)
    run_end = at[0]
    while run_end + 1 < len(s) and score[run_end + 1] <= m + 1e-9:
        run_end += 1
    return Passability(min_free_width_m=_r(fw.min(), 6), min_free_height_m=_r(fh.min(), 6), needed_width_m=_r(nw, 6),
                       needed_height_m=_r(nh, 6), passable=bool(m >= -1e-9),
                       s_of_min_m=_r(0.5 * (s[at[0]] + s[run_end]), 6))


# ----------------------------------------------------------------------------------------------
# The generator
# ----------------------------------------------------------------------------------------------
def _r(x: float, nd: int = 4) -> float:
    return float(round(float(x), nd)) + 0.0  # + 0.0: no "-0.0" in files


@dataclass
class GeneratedTunnel:
    """A drawn tunnel: its file mapping, label and the drawn parameters (for the header)."""
    family: str
    seed: int
    data: dict
    label: Passability
    notes: list[str] = field(default_factory=list)
    attempts: int = 1
    vehicle: str = ""

    def spec(self) -> TunnelSpec:
        return tunnels.tunnel_from_mapping(self.data)

    @property
    def length_m(self) -> float:
        return Centerline(_with_defaults(self.data)).length

    def header(self) -> str:
        lab = self.label
        lines = [
            f"Generated tunnel: family {self.family}, seed {self.seed} (python -m dapcf.world generate; "
            f"dapcf.tunnel_generator, distribution v{DISTRIBUTION_VERSION}, {self.attempts} draw(s)).",
            f"Vehicle {self.vehicle}: collision cylinder radius {lab.needed_width_m / 2:.4g} m, height "
            f"{lab.needed_height_m:.4g} m -> needs a free width of {lab.needed_width_m:.3f} m and a free "
            f"height of {lab.needed_height_m:.3f} m.",
            f"passable: {'yes' if lab.passable else 'no'} (min free width {lab.min_free_width_m:.4f} m, "
            f"needed {lab.needed_width_m:.4f} m; min free height {lab.min_free_height_m:.4f} m, needed "
            f"{lab.needed_height_m:.4f} m; tightest at s = {lab.s_of_min_m:.3f} m of {self.length_m:.3f} m)",
            *self.notes,
        ]
        return "".join(f"# {ln}\n" for ln in lines)

    def to_yaml(self) -> str:
        body = yaml.safe_dump(self.data, sort_keys=False, default_flow_style=None, width=110)
        return self.header() + body


class _Draft:
    """A tunnel being drawn, in its own frame (entry at the origin, heading 0)."""

    def __init__(self, w0: float, h0: float):
        self.w0, self.h0 = _r(w0), _r(h0)
        self.pieces: list[dict] = []
        self.profile: list[dict] = []
        self.s = 0.0
        self.z = 0.0                 # floor height above the entry
        self.heading = 0.0           # degrees, turns summed
        self.turn_used = 0.0
        self.box_groups: list[tuple[float, float, list[tuple[float, float, float, float]]]] = []
        self.box_heading: Optional[float] = None
        self.openings: list[dict] = []
        self.fans: list[tuple[float, float, float, float, float, float]] = []  # s, l, u, axis sign, speed, diameter
        self.notes: list[str] = []

    def straight(self, length: float) -> None:
        length = _r(length)
        if self.pieces and self.pieces[-1]["kind"] == "straight":  # one piece per straight run
            self.pieces[-1]["length_m"] = _r(self.pieces[-1]["length_m"] + length)
        else:
            self.pieces.append({"kind": "straight", "length_m": length})
        self.s += length

    def arc(self, radius: float, angle: float, turn: str) -> None:
        radius, angle = _r(radius), _r(angle)
        self.pieces.append({"kind": "arc", "radius_m": radius, "angle_deg": angle, "turn": turn})
        self.s += radius * math.radians(angle)
        self.heading += angle if turn == "left" else -angle
        self.turn_used += angle

    def sloped(self, length: float, rise: float) -> None:
        length, rise = _r(length), _r(rise)
        self.pieces.append({"kind": "sloped", "length_m": length, "rise_m": rise})
        self.s += length
        self.z += rise

    def note(self, text: str) -> None:
        self.notes.append(text)


def _gap(rng: np.random.Generator, need: float, room: float, passable: bool) -> float:
    if passable:
        return need + 2.0 * rng.uniform(MIN_CLEARANCE_M, min(0.12, 0.5 * (room - 0.05 - need)))
    return max(0.03, need - rng.uniform(0.02, 0.15))


def _seg_contraction(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    c = rng.uniform(MIN_CLEARANCE_M, min(0.10, 0.5 * (d.w0 - nw - 0.06)))
    w_min = _r(nw + 2.0 * c)
    t_in, narrow, t_out = _r(rng.uniform(0.3, 1.0)), _r(rng.uniform(0.3, 2.0)), _r(rng.uniform(0.3, 1.0))
    s0 = _r(d.s)
    for s, w in ((s0, d.w0), (s0 + t_in, w_min), (s0 + t_in + narrow, w_min), (s0 + t_in + narrow + t_out, d.w0)):
        d.profile.append({"s_m": _r(s), "width_m": w, "height_m": d.h0})
    d.straight(t_in + narrow + t_out)
    d.note(f"contraction at s = {s0:.3f} m: {d.w0:.3f} -> {w_min:.4f} m ({(w_min - nw) / 2 * 100:.1f} cm a side) "
           f"over {t_in:.3f} m, narrow for {narrow:.3f} m, back over {t_out:.3f} m")


def _seg_bend(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    rest = MAX_TURN_DEG - d.turn_used
    n = int(rng.integers(1, 4))
    total = rng.uniform(30.0, rest)
    angles = MIN_ARC_DEG + (total - n * MIN_ARC_DEG) * rng.dirichlet(np.ones(n))
    parts = []
    for i, a in enumerate(angles):
        if i > 0:
            d.straight(rng.uniform(0.3, 1.0))
        turn = "left" if rng.random() < 0.5 else "right"
        radius = rng.uniform(1.0, 2.5)
        d.arc(radius, a, turn)
        parts.append(f"{_r(a, 2):g}° {turn} at R {_r(radius, 3):g} m")
    d.note(f"bend: {', '.join(parts)} (total {sum(_r(a) for a in angles):.2f}°)")


def _slope_rise(length: float, pitch_deg: float) -> float:
    return _r(length * math.sin(math.radians(pitch_deg)))


def _seg_hump(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    up, l_up = rng.uniform(5.0, 20.0), _r(rng.uniform(0.6, 2.0))
    top = rng.uniform(0.0, 1.2)
    down = rng.uniform(5.0, 20.0)
    rise = _slope_rise(l_up, up)
    d.sloped(l_up, rise)
    if top >= 0.1:
        d.straight(top)
    l_down = _r(rise / math.sin(math.radians(down)))
    d.sloped(l_down, -rise)
    d.note(f"hump: up {up:.2f}° over {l_up:.3f} m (rise {rise:.4f} m), top {_r(top) if top >= 0.1 else 0:.3f} m, "
           f"down {math.degrees(math.asin(rise / l_down)):.2f}° over {l_down:.3f} m")


def _seg_slope(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    n = int(rng.integers(1, 4))
    parts = []
    for i in range(n):
        if i > 0 and rng.random() < 0.5:
            length = _r(rng.uniform(0.3, 1.0))
            d.straight(length)
            parts.append(f"level {length:.3f} m")
        mag = rng.uniform(4.0, 20.0)
        sign = 1.0 if rng.random() < 0.5 else -1.0
        length = _r(rng.uniform(0.6, 2.0))
        rise = _slope_rise(length, sign * mag)
        if d.z + rise < 0.0:
            rise = -rise
        d.sloped(length, rise)
        parts.append(f"{math.degrees(math.asin(rise / length)):+.2f}° over {length:.3f} m")
    d.note(f"slope: {', '.join(parts)}; floor ends {d.z:+.4f} m from the entry level")


def _seg_side_opening(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    n = int(rng.integers(1, 3))
    s = d.s + 0.2
    for i in range(n):
        if i > 0:
            s += rng.uniform(0.3, 1.0)
        side = "left" if rng.random() < 0.5 else "right"
        length = _r(rng.uniform(0.4, 1.0))
        bottom = _r(rng.uniform(0.0, 0.25) * d.h0)
        top = _r(bottom + rng.uniform(0.5, 1.0) * (d.h0 - bottom))
        speed = _r(rng.uniform(1.0, 4.0), 3)
        diameter = _r(min(0.5, rng.uniform(0.6, 1.0) * min(length, top - bottom)), 3)
        out = rng.uniform(0.05, 0.4)
        s0 = _r(s)
        d.openings.append({"side": side, "s_start_m": s0, "s_end_m": _r(s0 + length), "bottom_m": bottom, "top_m": top})
        sign = 1.0 if side == "left" else -1.0
        d.fans.append((s0 + 0.5 * length, sign * (0.5 * d.w0 + out), 0.5 * (bottom + top), -sign, speed, diameter))
        d.note(f"opening {side} at s = {s0:.3f}-{s0 + length:.3f} m, {bottom:.3f}-{top:.3f} m above the floor; "
               f"fan {speed:g} m/s, {diameter:g} m across, {out:.3f} m outside, blowing across the tunnel")
        s += length
    d.straight(s + 0.2 - d.s)


def _seg_box(d: _Draft, rng: np.random.Generator, nw: float, nh: float) -> None:
    n = int(rng.integers(1, 3))
    w0, h0, e = d.w0, d.h0, _BOX_INTO_WALL_M
    s = d.s + 0.5
    d.box_heading = d.heading
    for i in range(n):
        if i > 0:
            s += rng.uniform(nw + 0.3, nw + 1.0)
        kind = BOX_KINDS[int(rng.integers(len(BOX_KINDS)))]
        ok = bool(rng.random() < 0.6)
        length = _r(rng.uniform(0.1, 0.6))
        side = 1.0 if rng.random() < 0.5 else -1.0  # +1: left wall
        sname = "left" if side > 0 else "right"

        def from_wall(depth: float) -> tuple[float, float]:
            return (0.5 * w0 - depth, 0.5 * w0 + e) if side > 0 else (-0.5 * w0 - e, -0.5 * w0 + depth)

        rects = []
        if kind == "wall":
            g = _gap(rng, nw, w0, ok)
            rects.append((*from_wall(w0 - g), -e, h0 + e))
            what = f"on the {sname} wall, gap beside {g:.4f} m"
        elif kind == "slot":
            g = _gap(rng, nw, w0, ok)
            f = rng.uniform(0.2, 0.8)
            dl = f * (w0 - g)
            rects += [(0.5 * w0 - dl, 0.5 * w0 + e, -e, h0 + e), (-0.5 * w0 - e, -0.5 * w0 + (w0 - g - dl), -e, h0 + e)]
            what = f"on both walls, slot {g:.4f} m wide"
        elif kind == "floor":
            g = _gap(rng, nh, h0, ok)
            rects.append((-0.5 * w0 - e, 0.5 * w0 + e, -e, h0 - g))
            what = f"on the floor, gap above {g:.4f} m"
        elif kind == "ceiling":
            g = _gap(rng, nh, h0, ok)
            rects.append((-0.5 * w0 - e, 0.5 * w0 + e, g, h0 + e))
            what = f"from the ceiling, gap below {g:.4f} m"
        else:
            via = "beside" if rng.random() < 0.5 else "above"
            g_side = _gap(rng, nw, w0, ok and via == "beside")
            g_top = _gap(rng, nh, h0, ok and via == "above")
            rects.append((*from_wall(w0 - g_side), -e, h0 - g_top))
            what = f"in the {sname} floor corner, gap beside {g_side:.4f} m, above {g_top:.4f} m"
        s0 = _r(s)
        d.box_groups.append((s0, _r(s0 + length), rects))
        d.note(f"box ({kind}) at s = {s0:.3f}-{s0 + length:.3f} m {what}: drawn {'passable' if ok else 'blocking'}")
        s += length
    d.straight(s + 0.5 - d.s)


_SEGMENTS = {"contraction": _seg_contraction, "bend": _seg_bend, "hump": _seg_hump, "slope": _seg_slope,
             "side-opening": _seg_side_opening, "box": _seg_box}


def _draw(family: str, rng: np.random.Generator, nw: float, nh: float) -> _Draft:
    d = _Draft(rng.uniform(max(0.6, nw + 0.2), max(0.9, nw + 0.5)), rng.uniform(max(0.5, nh + 0.3), max(0.9, nh + 0.7)))
    d.note(f"section {d.w0:.4f} m wide, {d.h0:.4f} m high")
    d.straight(rng.uniform(0.8, 1.5))
    if family != "mixed":
        _SEGMENTS[family](d, rng, nw, nh)
    else:
        kinds = []
        for i in range(int(rng.integers(2, 5))):
            if d.s > _MIXED_MAX_LENGTH_M:
                break
            allowed = [k for k in _SEGMENTS if not (k == "box" and "box" in kinds)
                       and not (k == "bend" and MAX_TURN_DEG - d.turn_used < 30.0)]
            kind = allowed[int(rng.integers(len(allowed)))]
            if i > 0:
                d.straight(rng.uniform(0.5, 1.0))
            _SEGMENTS[kind](d, rng, nw, nh)
            kinds.append(kind)
        d.notes.insert(1, f"mixed: {' + '.join(kinds)}")
    d.straight(rng.uniform(0.8, 1.5))
    return d


def _finish(d: _Draft, name: str) -> dict:
    heading = _r((-d.box_heading) % 360.0) if d.box_heading is not None else 0.0
    heading = 0.0 if heading == 360.0 else heading
    data: dict[str, Any] = {"name": name, "width_m": d.w0, "height_m": d.h0}
    if heading != 0.0:
        data["heading_deg"] = heading
    data["pieces"] = d.pieces
    if d.profile:
        data["profile"] = d.profile
    cl = Centerline(_with_defaults(data))
    if d.box_groups:
        boxes = []
        for s0, s1, rects in d.box_groups:
            for l0, l1, u0, u1 in rects:
                pts = np.array([cl.point(s, l, u) for s in (s0, s1) for l in (l0, l1) for u in (u0, u1)])
                boxes.append({"min_m": [_r(x) for x in pts.min(axis=0)], "max_m": [_r(x) for x in pts.max(axis=0)]})
        data["boxes"] = boxes
    if d.fans:
        fans = []
        for s, l, u, sign, speed, diameter in d.fans:
            _, _, lat, _ = cl.frame(s)
            fans.append({"position_m": [_r(x) for x in cl.point(s, l, u)], "axis": [_r(x, 6) for x in sign * lat],
                         "speed_m_s": speed, "diameter_m": diameter})
        data["fans"] = fans
    if d.openings:
        data["openings"] = d.openings
    return data


def family_seed(family: str, seed: int) -> list[int]:
    """The entropy of a family's generator: the seed and a stable hash of the family name."""
    return [int(seed), zlib.crc32(family.encode())]


def generate(family: str, seed: int, vehicle: Union[None, PathLike, VehicleParams] = None) -> GeneratedTunnel:
    """Draw a tunnel of ``family`` (one of :data:`FAMILIES`) with ``seed`` for ``vehicle``."""
    if family not in FAMILIES:
        raise ConfigError(f"family: unknown family '{family}' (families: {', '.join(FAMILIES)})")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2 ** 63:
        raise ConfigError(f"seed: must be an integer in [0, 2^63), got {seed!r}")
    vp = _vehicle(vehicle)
    vname = vehicle if isinstance(vehicle, (str, os.PathLike)) else ("dapcf-250" if vehicle is None else "(params)")
    nw, nh = 2.0 * vp.collision_radius_m, vp.collision_height_m
    rng = np.random.default_rng(family_seed(family, int(seed)))
    last: Optional[Exception] = None
    for attempt in range(1, MAX_ATTEMPTS + 1):
        d = _draw(family, rng, nw, nh)
        data = _finish(d, f"{family}-{int(seed)}")
        try:
            spec = tunnels.tunnel_from_mapping(data)
            World(spec)
        except ConfigError as e:
            last = e
            continue
        return GeneratedTunnel(family=family, seed=int(seed), data=data, label=_label(config.to_dict(spec), vp), notes=d.notes,
                               attempts=attempt, vehicle=str(vname))
    raise RuntimeError(f"no valid {family} tunnel in {MAX_ATTEMPTS} draws for seed {seed} (last: {last})")


def contraction(clearance_m: float, narrow_length_m: float = 1.0, width_m: float = 0.6, height_m: float = 0.6,
                taper_m: float = 0.5, vehicle: Union[None, PathLike, VehicleParams] = None) -> GeneratedTunnel:
    """A fixed contraction: straight 1.2 m, taper, ``narrow_length_m`` at the vehicle's width plus
    ``2 clearance_m``, taper back, straight 1.2 m (the issue's 10-seed flight cases)."""
    vp = _vehicle(vehicle)
    nw = 2.0 * vp.collision_radius_m
    w_min = _r(nw + 2.0 * clearance_m)
    if not 0.0 < w_min < width_m:
        raise ConfigError(f"clearance_m: the narrow width {w_min} m must lie in (0, width_m = {width_m})")
    d = _Draft(width_m, height_m)
    d.straight(1.2)
    s0 = d.s
    for s, w in ((s0, d.w0), (s0 + taper_m, w_min), (s0 + taper_m + narrow_length_m, w_min),
                 (s0 + 2 * taper_m + narrow_length_m, d.w0)):
        d.profile.append({"s_m": _r(s), "width_m": w, "height_m": d.h0})
    d.straight(2 * taper_m + narrow_length_m)
    d.straight(1.2)
    d.note(f"fixed contraction: {d.w0} -> {w_min} m ({clearance_m * 100:g} cm a side) for {narrow_length_m} m")
    data = _finish(d, f"contraction-{clearance_m * 100:g}cm")
    return GeneratedTunnel(family="contraction", seed=0, data=data, label=passability(data, vp), notes=d.notes,
                           vehicle=str(vehicle or "dapcf-250"))


def write(gen: GeneratedTunnel, out: PathLike) -> Path:
    """Write the tunnel file (header comment + YAML); OSError if the path cannot be written."""
    p = Path(out)
    p.write_text(gen.to_yaml())
    return p
