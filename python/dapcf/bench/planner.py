"""python -m dapcf.bench planner [--json] [--repeats N] [--resolution M]

Planner benchmark in the three paper tunnels (straight, sloped, curved) at 0.05 m voxels:

* map update: the flight's LiDAR (dapcf.Lidar defaults: 180 x 16 beams, 1 cm range noise,
  non-repetitive pattern, no-return beams at max range) scans from the centre line every 0.1 m
  (10 Hz at 1 m/s) and every scan goes into the flight's map (FlightParams().map: 2 m carving
  range, 0.6 m distance field, bounds = the world's box plus the flight's margin, only the
  mission's geofence mapped) with ray casting
  and the incremental dynamicEDT3D update; ``map_update_ms`` is the mean time per scan;
* front end: A* (median of warm runs: the distance-field cache is reused while the map is
  unchanged; ``front_end_cold_ms`` is one run of a fresh A*) from 0.3 m inside the entry to 0.3 m before the exit on the map built from scans;
* back end: MINCO with the collision term, warm-started from the A* waypoints (``pieces``,
  ``iterations``), and the same with the path cut into ~10 pieces (``back_end_10_ms``);
* replan: the full planner (front end + back end + dense certificate) as in a replan;
* Mid-360 frames (``--no-mid360`` skips them): the realistic perception's LiDAR (a full-rate
  20 000-point frame, its datasheet noise, mounted as `fly --perception realistic` mounts it)
  every 0.1 m of the centre line into the
  flight's map, once with each scan rule (``beam_vote``, the realistic perception's, and
  OctoMap's ``any_hit``), and with the beam vote from an upright sensor
  (``beam_vote_upright``); per run the mean and largest update per frame, the map's free width
  across the centre line (``mapped_width_mean_m``, ``mapped_width_min_m``; the true width is
  0.6 m) and the smallest distance-field value on the centre line (``centre_distance_min_m``;
  the planner needs 0.205 m).

Times are medians over --repeats runs, measured side by side in this process. Targets:
back end <= 2 ms for ~10 pieces with the collision term, replan <= 20 ms, map update <= 10 ms
per 16-line scan and <= 20 ms per Mid-360 frame.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

TARGETS = {"back_end_ms": 2.0, "replan_ms": 20.0, "map_update_ms": 10.0, "mid360_frame_update_ms": 20.0}
TUNNELS = ("straight", "sloped", "curved")


def _build_map(core, world, resolution: float, spacing: float = 0.1, lidar_params=None, beam_vote=None):
    """Occupancy map of a tunnel from LiDAR scans along its centre line; per-scan times (ms)."""
    box = world.bounds
    flight = core.FlightParams()
    mp = flight.map
    mp.resolution_m = resolution
    if beam_vote is not None:
        mp.beam_vote = beam_vote
    mp.bounds_min_W = np.asarray(box.min_m) - flight.map_margin_m
    mp.bounds_max_W = np.asarray(box.max_m) + flight.map_margin_m
    omap = core.OccupancyMap(mp)
    if flight.map_geofence_only:  # as in flight: scans map only the mission's geofence
        core.restrict_map_to_geofence(omap, core.TunnelGeofence(world, flight.geofence))
    lidar_params = lidar_params or core.LidarParams()
    lidar = core.Lidar(world, lidar_params)
    scan = core.LidarScan()
    lidar.reset(1, scan)
    length = world.tunnel_length
    entry_t = np.asarray(world.centerline_tangent(0.0))
    exit_t = np.asarray(world.centerline_tangent(length))
    times = []
    for s in np.arange(-0.4, length + 0.4 + 1e-9, spacing):
        if s < 0.0:
            p = np.asarray(world.entry_point) + s * entry_t
        elif s > length:
            p = np.asarray(world.exit_point) + (s - length) * exit_t
        else:
            p = np.asarray(world.centerline_point(float(s)))
        state = core.VehicleState.hover(p, 2.575)
        lidar.scan_now(0.0, state, scan)
        pts = np.asarray(scan.points_B) + p  # level attitude: body axes = world axes
        origin = p + np.asarray(lidar_params.mount_position_B)
        t0 = time.perf_counter()
        st = omap.insert_scan(origin, pts)
        times.append((time.perf_counter() - t0) * 1e3)
        if st != core.Status.ok:
            raise RuntimeError(f"insert_scan failed: {st}")
    # Start and goal 0.3 m inside the ends: the simulated LiDAR reports nothing for beams without
    # a return, so the sky beyond the tunnel ends stays unknown, which the planner treats as solid.
    start = np.asarray(world.centerline_point(0.3))
    goal = np.asarray(world.centerline_point(length - 0.3))
    return omap, times, start, goal


def mapped_width(core, world, omap, step: float = 0.05) -> tuple[float, float]:
    """Free width of the map across the centre line inside the tunnel (0.3 m in from each end),
    at the centre line's height: from each centre-line point, the free run of voxels to either
    side, summed. (mean, smallest), m; the paper tunnels' true width is 0.6 m."""
    widths = []
    for x in np.arange(0.3, world.tunnel_length - 0.3 + 1e-9, step):
        c = np.asarray(world.centerline_point(float(x)))
        t = np.asarray(world.centerline_tangent(float(x)))
        n = np.cross([0.0, 0.0, 1.0], t)
        n /= np.linalg.norm(n)
        w = 0.0
        for side in (1.0, -1.0):
            d = 0.0
            while d < 1.0 and omap.occupancy(c + side * (d + 0.005) * n) == core.Occupancy.free:
                d += 0.01
            w += d
        widths.append(w)
    return float(np.mean(widths)), float(np.min(widths))


def centre_distance(world, omap, step: float = 0.05) -> float:
    """Smallest distance-field value on the centre line inside the tunnel (0.3 m in from each
    end), m: what the planner's clearance test reads there (it needs 0.205 m)."""
    s = np.arange(0.3, world.tunnel_length - 0.3 + 1e-9, step)
    return float(min(omap.distance(np.asarray(world.centerline_point(float(x)))) for x in s))


def mid360_frames(core, world, resolution: float) -> dict:
    """Full-rate Mid-360 frames (20 000 points) every 0.1 m of the centre line into the
    realistic perception's map, with each of the two scan rules side by side."""
    from ..fly import PERCEPTION  # the realistic perception's sensor and mount

    mount = PERCEPTION["realistic"]["sim"]["lidar"]["mount_rpy_deg"]
    out = {}
    for rule, vote, rpy in (("beam_vote", True, mount), ("any_hit", False, mount), ("beam_vote_upright", True, [0, 0, 0])):
        lp = core.LidarParams()
        lp.model = core.LidarModel.mid360
        lp.mount_rpy_deg = np.asarray(rpy, dtype=float)
        omap, ms, _, _ = _build_map(core, world, resolution, lidar_params=lp, beam_vote=vote)
        mean_w, min_w = mapped_width(core, world, omap)
        out[rule] = {"update_ms": statistics.mean(ms), "update_max_ms": max(ms), "frames": len(ms),
                     "mapped_width_mean_m": mean_w, "mapped_width_min_m": min_w,
                     "centre_distance_min_m": centre_distance(world, omap)}
    return out


def _median_ms(fn, repeats: int):
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def run(repeats: int = 5, resolution: float = 0.05, mid360: bool = True) -> dict:
    from dapcf import _core as core
    from dapcf import tunnels

    result: dict = {"resolution_m": resolution, "repeats": repeats, "targets": TARGETS}
    all_scans = []
    for name in TUNNELS:
        world = tunnels.make_world(tunnel=name)
        omap, scan_ms, start, goal = _build_map(core, world, resolution)
        all_scans += scan_ms
        params = core.PlannerParams()
        astar = core.AStarFrontEnd(params.astar)
        cold_ms, _ = _median_ms(lambda: core.AStarFrontEnd(params.astar).search(omap, start, goal), 1)
        fe_ms, (fe_status, fe) = _median_ms(lambda: astar.search(omap, start, goal), repeats)
        entry = {"front_end_ms": fe_ms, "front_end_cold_ms": cold_ms, "front_end_status": fe_status.name, "reached_goal": fe.reached_goal,
                 "map_update_ms": statistics.mean(scan_ms), "scans": len(scan_ms)}
        if fe_status == core.Status.ok:
            wp = np.asarray(fe.waypoints)
            v_max = 0.6
            seg = np.linalg.norm(np.diff(wp, axis=0), axis=1)
            T0 = np.maximum(seg / (params.initial_speed_fraction * v_max), params.min_piece_duration_s)
            T0[0] += v_max / params.minco.a_max_m_s2
            T0[-1] += v_max / params.minco.a_max_m_s2
            minco = core.MincoOptimizer(params.minco)
            head, tail = core.BoundaryState(wp[0]), core.BoundaryState(wp[-1])
            be_ms, (be_status, traj, info) = _median_ms(
                lambda: minco.optimize(head, tail, wp[1:-1], T0, omap, core.SpeedLimitProfile(v_max)), repeats)
            # The target is stated for 10 pieces: the same tunnel cut into ~10 segments.
            ap10 = core.AStarParams()
            ap10.max_segment_length_m = fe.path_length_m / 10.0 + 1e-3
            st10, fe10 = core.AStarFrontEnd(ap10).search(omap, start, goal)
            if st10 == core.Status.ok:
                wp10 = np.asarray(fe10.waypoints)
                seg10 = np.linalg.norm(np.diff(wp10, axis=0), axis=1)
                T10 = np.maximum(seg10 / (params.initial_speed_fraction * v_max), params.min_piece_duration_s)
                T10[0] += v_max / params.minco.a_max_m_s2
                T10[-1] += v_max / params.minco.a_max_m_s2
                b10_ms, (_, _, info10) = _median_ms(
                    lambda: minco.optimize(core.BoundaryState(wp10[0]), core.BoundaryState(wp10[-1]), wp10[1:-1],
                                           T10, omap, core.SpeedLimitProfile(v_max)), repeats)
                entry.update({"back_end_10_ms": b10_ms, "pieces_10": len(wp10) - 1})
            planner = core.DisturbanceAwarePlanner(params)
            rp_ms, out = _median_ms(lambda: planner.plan(0.0, core.BoundaryState(start), goal, v_max, omap), repeats)
            cert = out.certificate
            entry.update({
                "back_end_ms": be_ms, "back_end_status": be_status.name, "pieces": len(wp) - 1,
                "iterations": info.iterations, "evaluations": info.evaluations,
                "replan_ms": rp_ms, "replan_status": out.status.name, "replan_event": out.event.name,
                "certified": bool(cert.certified), "min_clearance_m": cert.min_clearance_m,
                "duration_s": planner.trajectory.duration if planner.has_trajectory else float("nan"),
            })
        if mid360:
            entry["mid360"] = mid360_frames(core, world, resolution)
        result[name] = entry
    if mid360:
        frames = [result[n]["mid360"] for n in TUNNELS]
        result["mid360_frame_update_ms"] = statistics.mean(f["beam_vote"]["update_ms"] for f in frames)
        result["mid360_frame_update_max_ms"] = max(f["beam_vote"]["update_max_ms"] for f in frames)
        result["mid360_vote_over_any_hit"] = result["mid360_frame_update_ms"] / statistics.mean(
            f["any_hit"]["update_ms"] for f in frames)
    result["map_update_ms"] = statistics.mean(all_scans)
    result["map_update_max_ms"] = max(all_scans)
    result["map_update_first_scan_ms"] = all_scans[0]
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench planner", description=__doc__.splitlines()[2])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=5, help="runs per measurement (median)")
    ap.add_argument("--resolution", type=float, default=0.05, help="voxel size, m")
    ap.add_argument("--no-mid360", action="store_true", help="skip the Mid-360 frame updates")
    args = ap.parse_args(argv)
    if args.repeats < 1 or not args.resolution > 0.0:
        print("dapcf.bench planner: --repeats must be >= 1 and --resolution > 0", file=sys.stderr)
        return 2
    res = run(args.repeats, args.resolution, mid360=not args.no_mid360)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"planner benchmark at {args.resolution:.3f} m voxels (median of {args.repeats})")
    print(f"  map update per scan: mean {res['map_update_ms']:.2f} ms, max {res['map_update_max_ms']:.2f} ms "
          f"(target <= {TARGETS['map_update_ms']:.0f} ms)")
    for name in TUNNELS:
        e = res[name]
        if "back_end_ms" not in e:
            print(f"  {name:8s} front end {e['front_end_status']}")
            continue
        print(f"  {name:8s} front end {e['front_end_ms']:6.2f} ms (cold {e['front_end_cold_ms']:.2f}) | back end "
              f"{e['back_end_ms']:6.2f} ms, {e['pieces']:2d} pieces, {e['iterations']:3d} it"
              f" ({e.get('back_end_10_ms', float('nan')):.2f} ms with {e.get('pieces_10', 0)} pieces)"
              f" | replan {e['replan_ms']:6.2f} ms ({e['replan_event']}, certified={e['certified']},"
              f" clearance {e['min_clearance_m']:.3f} m)")
    if "mid360_frame_update_ms" in res:
        print(f"  Mid-360 frame update (beam vote): mean {res['mid360_frame_update_ms']:.2f} ms, max "
              f"{res['mid360_frame_update_max_ms']:.2f} ms (target <= {TARGETS['mid360_frame_update_ms']:.0f} ms), "
              f"{res['mid360_vote_over_any_hit']:.2f}x the any-hit rule's time")
        for name in TUNNELS:
            m = res[name]["mid360"]
            print(f"    {name:8s} mapped width, mean / smallest: beam vote {m['beam_vote']['mapped_width_mean_m']:.3f} / "
                  f"{m['beam_vote']['mapped_width_min_m']:.3f} m, any hit {m['any_hit']['mapped_width_mean_m']:.3f} / "
                  f"{m['any_hit']['mapped_width_min_m']:.3f} m (true 0.600 m); centre-line distance, smallest: "
                  f"{m['beam_vote']['centre_distance_min_m']:.3f} m, upright {m['beam_vote_upright']['centre_distance_min_m']:.3f} m")
    print(f"  targets: back end <= {TARGETS['back_end_ms']} ms, replan <= {TARGETS['replan_ms']} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
