"""Reference trajectories of the paper's tracking experiments (§IV), as quintic pieces.

Every trajectory is a ``dapcf._core.PolynomialTrajectory`` with times from 0. Curves are given
analytically (position and its first two derivatives in a path parameter θ); a time law θ(t)
starts and ends at rest with a smooth ramp; the pieces are quintic Hermite interpolants matching
position, velocity and acceleration at knots every ``knot_dt_s`` (C² continuous; the
interpolation error is O(Δt⁶), ≈1e-6 m at 0.05 s for these curves).

- hover: a constant position held for N seconds.
- circle: take-off climb from 0.10 m to 0.85 m, then two laps of a 4 × 4 m circle (radius 2 m)
  at ≤ 1.0 m/s and ≤ 4.0 m/s² (paper §IV, circular trajectory test).
- lemniscate: two laps of an 8 × 4 m lemniscate of Gerono, height 0.3–0.9 m (rising and falling
  once per lobe), starting at rest at 0.6 m at the tip of a lobe — out of the fan jet, which
  crosses the path at the crossing point — at ≤ 5.0 m/s and ≤ 8.0 m/s² (paper §IV).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Tuple

import numpy as np

from .._core import PolynomialTrajectory, TrajectoryPiece, quintic_piece

Curve = Callable[[np.ndarray], Tuple[np.ndarray, np.ndarray, np.ndarray]]  # θ → p, dp/dθ, d²p/dθ² (N, 3)


def pieces_from_samples(t: np.ndarray, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> list:
    """Quintic Hermite pieces through samples (K,) times and (K, 3) p, v, a."""
    out = []
    for k in range(len(t) - 1):
        T = float(t[k + 1] - t[k])
        out.append(quintic_piece(p[k], v[k], a[k], p[k + 1], v[k + 1], a[k + 1], T))
    return out


def rest_to_rest_piece(a: np.ndarray, b: np.ndarray, T: float) -> TrajectoryPiece:
    z = np.zeros(3)
    return quintic_piece(a, z, z, b, z, z, T)


def hold_piece(p: np.ndarray, T: float) -> TrajectoryPiece:
    c = np.zeros((3, 6))
    c[:, 0] = p
    return TrajectoryPiece(T, c)


@dataclass(frozen=True)
class TimeLaw:
    """θ(t): θ̇ ramps 0 → ω over T_r (quintic smoothstep), holds, ramps back to 0; total span Θ."""
    omega: float       # cruise rate [rad/s]
    ramp_s: float      # ramp duration [s]
    span: float        # total θ travelled [rad]

    @property
    def cruise_s(self) -> float:
        return (self.span - self.omega * self.ramp_s) / self.omega  # each ramp covers ω T_r / 2

    @property
    def duration_s(self) -> float:
        return 2 * self.ramp_s + self.cruise_s

    def __call__(self, t: np.ndarray):
        """θ − θ_start, θ̇, θ̈ at times t (array)."""
        t = np.asarray(t, dtype=float)
        w, Tr, Tc = self.omega, self.ramp_s, self.cruise_s
        th, thd, thdd = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)

        def up(x):  # smoothstep s, its integral S, its derivative s' on x ∈ [0, 1]
            s = x**3 * (10 - 15 * x + 6 * x**2)
            S = x**4 * (2.5 - 3 * x + x**2)
            ds = 30 * x**2 * (1 - x) ** 2
            return s, S, ds

        r1 = t < Tr
        x = np.clip(t / Tr, 0, 1)
        s, S, ds = up(x)
        th[r1], thd[r1], thdd[r1] = (w * Tr * S)[r1], (w * s)[r1], (w * ds / Tr)[r1]
        c = (t >= Tr) & (t < Tr + Tc)
        th[c] = w * Tr / 2 + w * (t[c] - Tr)
        thd[c] = w
        r2 = t >= Tr + Tc
        y = np.clip((t - Tr - Tc) / Tr, 0, 1)
        s2, S2, ds2 = up(y)
        # Mirror of the ramp-up: θ̇ = ω (1 − s(y)).
        th[r2] = (w * Tr / 2 + w * Tc + w * Tr * (y - S2))[r2]
        thd[r2] = (w * (1 - s2))[r2]
        thdd[r2] = (-w * ds2 / Tr)[r2]
        return th, thd, thdd


def _limits(curve: Curve, theta0: float, law: TimeLaw, n: int = 4000) -> Tuple[float, float]:
    t = np.linspace(0.0, law.duration_s, n)
    th, thd, thdd = law(t)
    _, d1, d2 = curve(theta0 + th)
    v = d1 * thd[:, None]
    a = d2 * (thd**2)[:, None] + d1 * thdd[:, None]
    return float(np.linalg.norm(v, axis=1).max()), float(np.linalg.norm(a, axis=1).max())


def fit_time_law(curve: Curve, theta0: float, span: float, v_max: float, a_max: float) -> TimeLaw:
    """The fastest law (bisection on ω, the ramp stretched until the acceleration fits) with
    max speed ≤ v_max and max acceleration ≤ a_max along the curve."""
    th = np.linspace(theta0, theta0 + span, 4000)
    _, d1, _ = curve(th)
    hi = v_max / float(np.linalg.norm(d1, axis=1).max())   # speed bound alone
    lo = 0.0

    def law_for(w: float) -> TimeLaw | None:
        # The shortest ramp whose acceleration fits (tangential peak 1.875 ω |p'| / T_r).
        for Tr in np.geomspace(0.2, 0.45 * span / w, 40):
            law = TimeLaw(w, float(Tr), span)
            if law.cruise_s < 0:
                return None
            vm, am = _limits(curve, theta0, law)
            if vm <= v_max * (1 + 1e-9) and am <= a_max:
                return law
        return None

    best = law_for(hi)
    if best is not None:
        return best
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        law = law_for(mid)
        if law is None:
            hi = mid
        else:
            lo, best = mid, law
    if best is None:
        raise ValueError("no time law satisfies the limits")
    return best


def sample_curve(curve: Curve, theta0: float, law: TimeLaw, t: np.ndarray):
    th, thd, thdd = law(t)
    p, d1, d2 = curve(theta0 + th)
    v = d1 * thd[:, None]
    a = d2 * (thd**2)[:, None] + d1 * thdd[:, None]
    return p, v, a


def curve_pieces(curve: Curve, theta0: float, law: TimeLaw, knot_dt_s: float) -> list:
    n = max(2, int(math.ceil(law.duration_s / knot_dt_s)) + 1)
    t = np.linspace(0.0, law.duration_s, n)
    p, v, a = sample_curve(curve, theta0, law, t)
    # Exact rest at both ends (the law is at rest there up to round-off).
    v[0] = v[-1] = a[0] = a[-1] = 0.0
    return pieces_from_samples(t, p, v, a)


# --- the paper's trajectories -------------------------------------------------------------------

HOVER_XY = (0.0, 0.3)          # 0.3 m from the side wall at y = 0 (scene wall-room)
CIRCLE_RADIUS_M = 2.0          # 4 × 4 m circle centred at the origin (scene circle-room)
CIRCLE_HEIGHT_M = 0.85
CIRCLE_TAKEOFF_M = 0.10
CIRCLE_START_RAD = math.pi / 4  # take-off point clear of the four boxes (at 0°, 90°, 180°, 270°)
LEMNISCATE_A_M = 4.0           # Gerono: x = a sin θ (8 m wide), y = (a/2) sin 2θ (4 m tall)
LEMNISCATE_Z_M = (0.6, 0.3)    # z = 0.6 + 0.3 sin 2θ: 0.6 m at the tips and the crossing
LEMNISCATE_START_RAD = math.pi / 2  # tip of the x > 0 lobe


def hover_trajectory(height_m: float, duration_s: float) -> PolynomialTrajectory:
    return PolynomialTrajectory([hold_piece(np.array([*HOVER_XY, height_m]), duration_s)], 0.0, 0.0)


def circle_curve(theta: np.ndarray):
    r, z = CIRCLE_RADIUS_M, CIRCLE_HEIGHT_M
    c, s = np.cos(theta), np.sin(theta)
    zero = np.zeros_like(theta)
    p = np.stack([r * c, r * s, np.full_like(theta, z)], axis=1)
    d1 = np.stack([-r * s, r * c, zero], axis=1)
    d2 = np.stack([-r * c, -r * s, zero], axis=1)
    return p, d1, d2


def lemniscate_curve(theta: np.ndarray):
    a = LEMNISCATE_A_M
    z0, dz = LEMNISCATE_Z_M
    s, c = np.sin(theta), np.cos(theta)
    s2, c2 = np.sin(2 * theta), np.cos(2 * theta)
    p = np.stack([a * s, 0.5 * a * s2, z0 + dz * s2], axis=1)
    d1 = np.stack([a * c, a * c2, 2 * dz * c2], axis=1)
    d2 = np.stack([-a * s, -2 * a * s2, -4 * dz * s2], axis=1)
    return p, d1, d2


@dataclass(frozen=True)
class TrackingTrajectory:
    trajectory: PolynomialTrajectory
    measure_from_s: float   # start of the measured part (after take-off and settle)
    measure_to_s: float


def circle_trajectory(v_max: float = 1.0, a_max: float = 4.0, laps: int = 2, climb_s: float = 2.5,
                      settle_s: float = 1.0, knot_dt_s: float = 0.05) -> TrackingTrajectory:
    """Take-off climb 0.10 → 0.85 m at 45° on the circle, settle, then ``laps`` laps."""
    theta0 = CIRCLE_START_RAD
    top = circle_curve(np.array([theta0]))[0][0]
    ground = top.copy()
    ground[2] = CIRCLE_TAKEOFF_M
    law = fit_time_law(circle_curve, theta0, 2 * math.pi * laps, v_max, a_max)
    pieces = [rest_to_rest_piece(ground, top, climb_s), hold_piece(top, settle_s)]
    pieces += curve_pieces(circle_curve, theta0, law, knot_dt_s)
    t0 = climb_s + settle_s
    return TrackingTrajectory(PolynomialTrajectory(pieces, 0.0, 0.0), t0, t0 + law.duration_s)


def lemniscate_trajectory(v_max: float = 5.0, a_max: float = 8.0, laps: int = 2, settle_s: float = 1.0,
                          knot_dt_s: float = 0.05) -> TrackingTrajectory:
    """Start hovering at the lobe tip (4, 0, 0.6 m), settle, then ``laps`` laps."""
    th0 = LEMNISCATE_START_RAD
    start = lemniscate_curve(np.array([th0]))[0][0]
    law = fit_time_law(lemniscate_curve, th0, 2 * math.pi * laps, v_max, a_max)
    pieces = [hold_piece(start, settle_s)] + curve_pieces(lemniscate_curve, th0, law, knot_dt_s)
    return TrackingTrajectory(PolynomialTrajectory(pieces, 0.0, 0.0), settle_s, settle_s + law.duration_s)
