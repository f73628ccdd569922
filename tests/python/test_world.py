"""World, tunnel files, aerodynamics bindings and the ``python -m dapcf.world`` CLI."""
import json
import math

import numpy as np
import pytest

from dapcf import ConfigError, _core, tunnels, world
from dapcf.vehicles import load_vehicle


def test_presets_load_and_match_the_paper_dimensions():
    assert set(tunnels.tunnel_names()) >= {"straight", "sloped", "curved"}
    st = tunnels.make_world(tunnel="straight")
    assert st.tunnel_length == pytest.approx(3.6)
    assert st.signed_distance(np.array([1.8, 0.0, 0.3])) == pytest.approx(0.3)
    sl = tunnels.make_world(tunnel="sloped")
    assert sl.cross_section_size(1.8)[1] == pytest.approx(1.2)
    assert sl.cross_section_size(0.0)[1] == pytest.approx(0.6)
    cu = tunnels.make_world(tunnel="curved")
    assert cu.tunnel_length == pytest.approx(3.6, abs=1e-3)
    # On the arc, 0.1 m outside the centre line toward the outer wall (radius 2.3 m).
    a = -math.pi / 4
    p = np.array([2.1 * math.cos(a), 2.0 + 2.1 * math.sin(a), 0.3])
    assert cu.signed_distance(p) == pytest.approx(0.2)
    room = tunnels.make_world(scene="wall-room")
    assert room.signed_distance(np.array([0.0, 0.3, 0.2])) == pytest.approx(0.2)


def test_contraction_tunnel_from_a_user_file(tmp_path):
    f = tmp_path / "contraction.yaml"
    f.write_text(
        "name: contraction\n"
        "pieces:\n  - {kind: straight, length_m: 4.0}\n"
        "profile:\n"
        "  - {s_m: 0.0, width_m: 0.8, height_m: 1.0}\n"
        "  - {s_m: 2.0, width_m: 0.5, height_m: 1.0}\n"
        "  - {s_m: 4.0, width_m: 0.8, height_m: 1.0}\n"
        "boxes:\n  - {min_m: [3.0, -0.4, 0.0], max_m: [3.2, -0.2, 0.3]}\n"
    )
    w = tunnels.make_world(tunnel_file=f)
    assert w.signed_distance(np.array([1.0, 0.0, 0.5])) == pytest.approx(0.325 / math.sqrt(1 + 0.075 ** 2))
    hit = w.raycast(np.array([2.0, 0.0, 0.5]), np.array([0.0, -1.0, 0.0]), 5.0)
    assert hit.hit and hit.distance_m == pytest.approx(0.25)
    assert w.signed_distance(np.array([3.1, -0.3, 0.2])) < 0.0  # inside the box
    grid = np.stack(np.meshgrid(np.linspace(0, 4, 9), [0.0], [0.5]), axis=-1).reshape(-1, 3)
    d = w.signed_distance_batch(grid)
    assert d.shape == (9,) and np.all(d > 0)


@pytest.mark.parametrize(
    "text, field",
    [
        ("pieces:\n  - {kind: straight, length_m: 3.0, colour: red}\n", "tunnel.pieces[0].colour"),
        ("pieces: [{kind: straight, length_m: 3.0}]\nbogus: 1\n", "tunnel.bogus"),
        ("pieces: [{kind: straight, length_m: 3.0}]\nwidth_m: -0.6\n", "tunnel.width_m"),
        ("pieces:\n  - {kind: arc, radius_m: 0.2, angle_deg: 90}\n", "tunnel.pieces[0].radius_m"),
        ("pieces:\n  - {kind: twisty}\n", "tunnel.pieces[0].kind"),
        ("pieces:\n  - {kind: straight, length_m: 3}\n  - {kind: arc, radius_m: 1, angle_deg: 270}\n"
         "  - {kind: straight, length_m: 3}\n", "tunnel.pieces"),
    ],
)
def test_bad_tunnel_files_name_the_field(tmp_path, text, field):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        tunnels.load_tunnel(f)
    assert str(e.value).startswith(f"{f}: {field}:"), str(e.value)  # the file, then the field


def test_unknown_preset_lists_the_presets():
    with pytest.raises(ConfigError, match="presets: curved, sloped, straight"):
        tunnels.load_tunnel("round")


def _probe(at, seconds=20.0, seed=0):
    return world.probe(tunnels.make_world(scene="wall-room"), np.array(at), seconds, seed, load_vehicle())


@pytest.mark.parametrize("z, target", [(0.2, 1.4), (0.6, 0.5), (1.0, 1.3)])
def test_hover_calibration_points(z, target):
    r = _probe([0.0, 0.3, z])
    assert r["mean_abs_force_z_N"] == pytest.approx(target, rel=0.2)
    # The steady part (turbulence averages out only slowly): pulled toward the wall at y = 0
    # by ≈ 0.06 N and rolled toward it by ≈ 0.003 N·m.
    vp = load_vehicle()
    fx = _core.AerodynamicEffect(tunnels.make_world(scene="wall-room"), vp, _core.AeroParams())
    st = _core.VehicleState.hover(np.array([0.0, 0.3, z]), vp.mass_kg * vp.gravity_m_s2 / 4)
    out, _ = fx.evaluate_steady(st)
    wr = fx.total_wrench(out, st)
    assert -0.08 < wr.f_ext_W[1] < -0.04
    assert 0.002 < wr.tau_ext_B[0] < 0.004


def test_probe_seeds_reproduce_and_differ():
    a, b, c = _probe([0, 0.3, 0.6], 2.0, 5), _probe([0, 0.3, 0.6], 2.0, 5), _probe([0, 0.3, 0.6], 2.0, 6)
    assert a == b
    assert a["mean_abs_force_z_N"] != c["mean_abs_force_z_N"]


def test_probe_cli_json(capsys):
    rc = world.main(["probe", "--scene", "wall-room", "--at", "0,0.3,0.2", "--seconds", "3", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("force_mean_N", "mean_abs_force_z_N", "torque_mean_Nm", "mean_norm_torque_Nm"):
        assert key in out
    assert len(out["force_mean_N"]) == 3 and len(out["torque_mean_Nm"]) == 3
    assert world.main(["probe", "--scene", "wall-room", "--at", "0,-1,0.5", "--json"]) == 2  # in the wall
    assert world.main(["probe", "--tunnel", "straight", "--at", "1,2", "--json"]) == 2


def test_aerodynamic_effect_in_the_simulator():
    vp = load_vehicle()
    w = tunnels.make_world(scene="wall-room")
    fx = _core.AerodynamicEffect(w, vp, _core.AeroParams())
    sim = _core.Simulator(vp, _core.SimulatorParams())
    hover = vp.mass_kg * vp.gravity_m_s2 / 4
    sim.reset(_core.VehicleState.hover(np.array([0.0, 0.5, 0.15]), hover), 1)
    sim.add_effect(fx)
    sim.set_rotor_command(np.full(4, hover))
    for _ in range(20):
        sim.step()
    d = sim.true_disturbance() if callable(getattr(sim, "true_disturbance", None)) else sim.true_disturbance
    assert d.force_W[2] > 0.5  # ground effect pushes up
    det = fx.last_details
    assert min(det.eta_ground) > 1.05 and det.confinement > 0


def test_steady_field_and_details():
    vp = load_vehicle()
    w = tunnels.make_world(tunnel="straight")
    fx = _core.AerodynamicEffect(w, vp, _core.AeroParams())
    pts = np.array([[1.8, 0.0, z] for z in (0.1, 0.3, 0.5)])
    res = fx.steady_field(pts, vp.mass_kg * vp.gravity_m_s2 / 4)
    fz = np.asarray(res["force_W"])[:, 2]
    assert fz[0] > fz[1] and fz[2] > fz[1]  # floor and ceiling both add thrust
    assert np.allclose(res["confinement"], 0.256, atol=0.003)


def test_show_writes_a_png(tmp_path):
    out = tmp_path / "sloped.png"
    assert world.main(["show", "--tunnel", "sloped", "--out", str(out)]) == 0
    assert out.stat().st_size > 10000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_lidar_and_collision_bindings():
    vp = load_vehicle()
    w = tunnels.make_world(tunnel="straight")
    lidar = _core.Lidar(w, _core.LidarParams())
    scan = _core.LidarScan()
    lidar.reset(3, scan)
    st = _core.VehicleState.hover(np.array([1.8, 0.0, 0.3]), 2.5)
    assert lidar.step(0.0, st, scan) == _core.Status.ok
    pts = scan.points_B
    assert pts.shape == (scan.count, 3) and scan.count > 1000
    cc = _core.CollisionChecker(w, vp)
    assert not cc.step(0.0, st).collided
    touch = _core.VehicleState.hover(np.array([1.8, 0.3 - vp.collision_radius_m + 0.005, 0.3]), 2.5)
    rep = cc.step(1.0, touch)
    assert rep.collided and rep.penetration_m == pytest.approx(0.005, abs=5e-4)


@pytest.mark.parametrize("name", ["straight", "sloped", "curved"])
def test_load_corridor_matches_the_world_of_the_same_file(name):
    c = tunnels.load_corridor(name)
    assert isinstance(c, _core.Corridor)
    w = tunnels.make_world(tunnel=name)
    assert c.length == w.tunnel_length
    for s in np.linspace(-0.5, c.length + 0.5, 23):
        assert np.array_equal(c.centerline_point(s), w.centerline_point(s))
        assert np.array_equal(c.centerline_tangent(s), w.centerline_tangent(s))
        assert np.array_equal(c.cross_section_size(s), w.cross_section_size(s))
    p = np.asarray(w.centerline_point(1.2)) + np.array([0.05, -0.1, 0.07])
    a, b = c.project(p), w.project(p)
    assert (a.s_m, a.lateral_m, a.height_m, a.vertical_offset_m) == (b.s_m, b.lateral_m, b.height_m,
                                                                     b.vertical_offset_m)
    assert np.array_equal(c.entry_point, w.entry_point) and np.array_equal(c.exit_point, w.exit_point)


def test_load_corridor_leaves_out_the_simulated_world(tmp_path):
    # Boxes, fans and openings belong to the simulated world: allowed, not part of the corridor,
    # not even checked against it (this opening runs past the tunnel's end).
    f = tmp_path / "site.yaml"
    f.write_text(
        "name: site\n"
        "heading_deg: 90.0\n"
        "pieces:\n  - {kind: straight, length_m: 2.0}\n  - {kind: arc, radius_m: 1.5, angle_deg: 90, turn: right}\n"
        "profile:\n  - {s_m: 0.0, width_m: 0.8, height_m: 1.0}\n  - {s_m: 2.0, width_m: 0.5, height_m: 0.8}\n"
        "boxes:\n  - {min_m: [3.0, -0.4, 0.0], max_m: [3.2, -0.2, 0.3]}\n"
        "fans:\n  - {position_m: [0.0, 1.0, 0.5], axis: [1.0, 0.0, 0.0]}\n"
        "openings:\n  - {side: left, s_start_m: 3.0, s_end_m: 9.0}\n"
        "ground_outside: false\n"
    )
    c = tunnels.load_corridor(f)
    assert c.length == pytest.approx(2.0 + 1.5 * math.pi / 2)
    assert np.allclose(c.centerline_point(1.0), [0.0, 1.0, 0.45], atol=1e-12)  # heading +y, h(1) = 0.9
    assert np.allclose(c.exit_point, [1.5, 3.5, 0.4], atol=1e-12)  # turned right, now heading +x
    assert np.allclose(c.centerline_tangent(c.length), [1.0, 0.0, 0.0], atol=1e-12)
    assert np.allclose(c.cross_section_size(1.0), [0.65, 0.9])
    t = c.project(np.array([1.5 + 1.0, 3.5 + 0.1, 0.3]))  # beyond the exit, 0.1 m to the left
    assert t.s_m == pytest.approx(c.length + 1.0) and t.lateral_m == pytest.approx(0.1)
    assert t.height_m == pytest.approx(0.3)
    with pytest.raises(ConfigError, match=r"\.yaml: tunnel\.openings\[0\]\.s_end_m"):
        tunnels.load_tunnel(f)  # the world does check it


@pytest.mark.parametrize(
    "text, field",
    [
        ("pieces: [{kind: straight, length_m: 3.0}]\nbogus: 1\n", "tunnel.bogus"),
        ("pieces:\n  - {kind: arc, radius_m: 0.2, angle_deg: 90}\n", "tunnel.pieces[0].radius_m"),
        ("pieces:\n  - {kind: straight, length_m: 3, colour: red}\n", "tunnel.pieces[0].colour"),
        ("pieces: [{kind: straight, length_m: 3.0}]\nprofile:\n  - {s_m: 1.0}\n  - {s_m: 0.5}\n", "tunnel.profile[1].s_m"),
        ("pieces: [{kind: straight, length_m: 3.0}]\nheight_m: 0\n", "tunnel.height_m"),
        ("width_m: 0.8\n", "tunnel.pieces"),  # a tunnel file without pieces is not the default tunnel
    ],
)
def test_load_corridor_names_the_bad_field(tmp_path, text, field):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        tunnels.load_corridor(f)
    assert str(e.value).startswith(f"{f}: {field}:"), str(e.value)  # the file, then the field


def test_world_and_tunnel_spec_give_their_corridor():
    spec = tunnels.load_tunnel("curved")
    w = _core.World(spec)
    c = w.corridor()
    del w  # the corridor is shared, not borrowed from the world
    d = _core.Corridor(spec)
    assert c.length == d.length == _core.Corridor(spec.corridor()).length
    assert np.array_equal(c.centerline_point(1.0), d.centerline_point(1.0))
    assert tunnels.make_world(scene="wall-room").corridor() is None
    cs = _core.CorridorSpec()
    cs.width_m = -1.0
    with pytest.raises(ConfigError, match="^width_m"):
        _core.Corridor(cs)


def test_probe_rejects_a_negative_seed_in_one_line():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "dapcf.world", "probe", "--tunnel", "straight", "--at", "0,0,0.3",
                          "--seed", "-1"], capture_output=True, text=True)
    assert out.returncode == 2 and "--seed" in out.stderr and out.stderr.count("\n") == 1, out.stderr


def test_world_figure_scales_its_colours_to_the_field(tmp_path):
    """One colour scale for all maps, up to the field's 99th percentile (the old fixed 3 N cap
    saturated the curved tunnel's near-wall bands), with an extension for what lies above."""
    from dapcf.tunnels import make_world
    from dapcf.world import show

    res = show(make_world(tunnel="curved"), str(tmp_path / "w.png"))
    assert res["colour_max_N"] > 3.0 and res["clipped_fraction"] <= 0.011
    assert (tmp_path / "w.png").stat().st_size > 20_000
