"""Generated tunnel families (``dapcf.tunnel_generator``, ``python -m dapcf.world generate``).

The passability label is checked against the C++ world, not against itself: free widths and
heights against the zero crossings of the world's signed distance across the section, and the
passable / not passable verdict against the collision checker's body (sim/collision.cpp) placed
anywhere in the section at the tightest point.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from dapcf import ConfigError, fly, tunnels
from dapcf import tunnel_generator as tg
from dapcf._core import CollisionChecker, World
from dapcf.vehicles import load_vehicle

VEHICLE = load_vehicle()
NW, NH = 2.0 * VEHICLE.collision_radius_m, VEHICLE.collision_height_m
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _section(world, s):
    """Floor point, lateral (left) and up axes, width and height of the section at s."""
    t = np.asarray(world.centerline_tangent(s))
    w, h = world.cross_section_size(s)
    lat = np.array([-t[1], t[0], 0.0]) / math.hypot(t[0], t[1])
    up = np.cross(t, lat)
    return np.asarray(world.centerline_point(s)) - 0.5 * h * up, lat, up, w, h


def _longest_free_run(world, a, d, lo, hi, step=1e-3):
    """Longest interval of a + x d, x in [lo, hi], with positive signed distance; runs that reach
    the ends of the scan (open to the outside) count as infinite. Zero crossings interpolated."""
    x = np.arange(lo, hi + step / 2, step)
    sd = world.signed_distance_batch(np.ascontiguousarray(a + x[:, None] * d))
    free = sd > 0.0
    best, i = 0.0, 0
    while i < len(x):
        if not free[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(x) and free[j + 1]:
            j += 1
        if i == 0 or j == len(x) - 1:
            return math.inf
        x0 = x[i - 1] + step * sd[i - 1] / (sd[i - 1] - sd[i])
        x1 = x[j] + step * sd[j] / (sd[j] - sd[j + 1])
        best = max(best, x1 - x0)
        i = j + 1
    return best


def _measured_free_size(world, s):
    """(widest free row, tallest free column) of the section at s, from the signed distance."""
    o, lat, up, w, h = _section(world, s)
    rows = [_longest_free_run(world, o + u * up, lat, -0.5 * w - 0.05, 0.5 * w + 0.05)
            for u in np.linspace(0.01, h - 0.01, 25)]
    cols = [_longest_free_run(world, o + l * lat, up, -0.05, h + 0.05)
            for l in np.linspace(-0.5 * w + 0.01, 0.5 * w - 0.01, 41)]
    return max(r for r in rows if math.isfinite(r)), max(c for c in cols if math.isfinite(c))


def _best_clearance(world, s, vehicle=VEHICLE):
    """Largest collision-checker clearance of a level body centred anywhere in the section at s
    (1 cm grid, then a pattern search). Exact in sign; a lower bound far from the walls."""
    checker = CollisionChecker(world, vehicle)
    o, lat, up, w, h = _section(world, s)

    def c(l, u):
        return checker.clearance(o + l * lat + u * up, LEVEL)

    grid = [(c(l, u), l, u) for l in np.arange(-0.5 * w, 0.5 * w + 1e-9, 0.01) for u in np.arange(0.0, h + 1e-9, 0.01)]
    best, l, u = max(grid)
    step = 0.008
    while step > 2e-4:
        moved = False
        for dl, du in ((step, 0), (-step, 0), (0, step), (0, -step), (step, step), (-step, -step), (step, -step),
                       (-step, step)):
            v = c(l + dl, u + du)
            if v > best:
                best, l, u, moved = v, l + dl, u + du, True
                break
        if not moved:
            step /= 2
    return best


def _boxes_at(gen, s):
    """Boxes of a box-family tunnel (entry at the origin, along +x) whose x-range holds s."""
    return [b for b in gen.data.get("boxes", []) if b["min_m"][0] <= s <= b["max_m"][0]]


def _is_corner(box, w, h):
    spans_width = box["min_m"][1] <= -0.5 * w and box["max_m"][1] >= 0.5 * w
    spans_height = box["min_m"][2] <= 0.0 and box["max_m"][2] >= h
    return not spans_width and not spans_height


# ----------------------------------------------------------------------------------------------
def test_same_seed_same_file_and_seeds_and_families_differ():
    for family in tg.FAMILIES:
        a = tg.generate(family, 11, VEHICLE).to_yaml()
        assert a == tg.generate(family, 11, VEHICLE).to_yaml(), family
        assert a != tg.generate(family, 12, VEHICLE).to_yaml(), family
    # The family is part of the seed: the same seed draws a different section in each family.
    sections = {(g.data["width_m"], g.data["height_m"]) for g in (tg.generate(f, 5, VEHICLE) for f in tg.FAMILIES)}
    assert len(sections) == len(tg.FAMILIES)


@pytest.mark.parametrize("family", tg.FAMILIES)
def test_200_seeds_load_and_build_and_follow_the_distribution(family, tmp_path):
    for seed in range(200):
        gen = tg.generate(family, seed, VEHICLE)
        text = gen.to_yaml()
        data = yaml.load(text, Loader=_Loader)
        assert data == gen.data
        if seed < 5:  # the file path of dapcf.fly (pure-Python YAML: slower)
            f = tmp_path / f"{family}-{seed}.yaml"
            tg.write(gen, f)
            spec = tunnels.load_tunnel(f)
        else:
            spec = tunnels.tunnel_from_mapping(data)
        world = World(spec)
        L = world.tunnel_length
        assert 2.0 < L < 20.0
        lab = gen.label
        assert f"# passable: {'yes' if lab.passable else 'no'} (" in text
        assert lab.needed_width_m == pytest.approx(NW) and lab.needed_height_m == pytest.approx(NH)
        assert 0.0 <= lab.s_of_min_m <= L
        pieces = data["pieces"]
        assert pieces[0]["kind"] == "straight" and pieces[-1]["kind"] == "straight"  # level ends
        pitches = [math.degrees(math.asin(p["rise_m"] / p["length_m"])) for p in pieces if p["kind"] == "sloped"]
        assert all(abs(p) <= 20.01 for p in pitches)
        arcs = [p for p in pieces if p["kind"] == "arc"]
        assert sum(p["angle_deg"] for p in arcs) <= 180.0 + 1e-6
        assert all(p["radius_m"] >= 1.0 for p in arcs)
        for fan in data.get("fans", []):
            assert 1.0 <= fan["speed_m_s"] <= 4.0
        if family == "contraction":
            assert lab.passable and lab.min_free_width_m >= NW + 2 * tg.MIN_CLEARANCE_M - 1e-9
            assert NW + 2 * 0.04 - 1e-9 <= min(p["width_m"] for p in data["profile"]) <= NW + 2 * 0.10 + 1e-9
        elif family == "bend":
            assert 1 <= len(arcs) <= 3 and lab.passable
            assert lab.min_free_width_m == pytest.approx(data["width_m"])
        elif family in ("hump", "slope"):
            assert pitches and lab.passable
            if family == "hump":
                assert sum(p["rise_m"] for p in pieces if p["kind"] == "sloped") == pytest.approx(0.0, abs=1e-9)
        elif family == "side-opening":
            assert 1 <= len(data["openings"]) == len(data["fans"]) <= 2 and lab.passable
            for fan, op in zip(data["fans"], data["openings"]):
                # Outside the opening's wall, blowing horizontally across the tunnel into it.
                c = world.project(np.array(fan["position_m"]))
                assert op["s_start_m"] <= c.s_m <= op["s_end_m"] and op["bottom_m"] <= c.height_m <= op["top_m"]
                assert abs(c.lateral_m) > 0.5 * data["width_m"] and (c.lateral_m > 0) == (op["side"] == "left")
                assert fan["axis"][2] == 0.0 and np.dot(fan["axis"], world.centerline_tangent(c.s_m)) == pytest.approx(0, abs=1e-6)
        elif family == "box":
            # Every box group was drawn passable or blocking: the label must agree with the draw.
            drawn = [n for n in gen.notes if n.startswith("box (")]
            assert 1 <= len(drawn) <= 2
            assert lab.passable == all(n.endswith("drawn passable") for n in drawn), (seed, drawn, lab)
            if lab.passable:
                assert min(lab.min_free_width_m - NW, lab.min_free_height_m - NH) >= 2 * tg.MIN_CLEARANCE_M - 1e-6
        if family == "mixed":
            assert 2 <= len([n for n in gen.notes if n.startswith("mixed: ")][0].split(" + ")) <= 4
            for b in data.get("boxes", []):  # boxes only on a segment along +x (axis-aligned section)
                c = world.project(0.5 * (np.array(b["min_m"]) + np.array(b["max_m"])))
                assert np.asarray(world.centerline_tangent(c.s_m))[:2] == pytest.approx([1.0, 0.0], abs=1e-9)


@pytest.mark.parametrize("family", ["contraction", "bend", "hump", "slope", "side-opening", "box"])
def test_label_matches_the_signed_distance_across_the_tightest_section(family):
    checked = 0
    for seed in range(12):
        gen = tg.generate(family, seed, VEHICLE)
        world = World(gen.spec())
        lab = gen.label
        w0, h0 = gen.data["width_m"], gen.data["height_m"]
        at = [lab.s_of_min_m]
        if family == "side-opening" and any(o["s_start_m"] - 0.3 <= at[0] <= o["s_end_m"] + 0.3
                                            for o in gen.data["openings"]):
            at = [0.5]  # the width is the same everywhere; look away from the holes
        if family == "box":  # the minima of width and height may lie at different groups
            if any(_is_corner(b, w0, h0) for b in gen.data["boxes"]):
                continue  # an L-shaped free section: checked with the collision body below
            at += [0.5 * (b["min_m"][0] + b["max_m"][0]) for b in gen.data["boxes"]]
        sizes = [_measured_free_size(world, s) for s in at]
        width, height = min(w for w, _ in sizes), min(h for _, h in sizes)
        assert width == pytest.approx(lab.min_free_width_m, abs=2e-3), (family, seed, at)
        if family in ("hump", "slope"):
            # Sloped pieces: the label's height is that of a level body, (h - nw sin θ) / cos θ.
            s = at[0]
            theta = max(abs(math.asin(world.centerline_tangent(x)[2])) for x in np.linspace(s - 0.2, s + 0.2, 41))
            assert lab.min_free_height_m <= (height - NW * math.sin(theta)) / math.cos(theta) + 2e-3
        else:
            assert height == pytest.approx(lab.min_free_height_m, abs=2e-3), (family, seed, at)
        # At the tightest point, the binding size is the measured one.
        w_min, h_min = sizes[0]
        if lab.min_free_width_m - NW <= lab.min_free_height_m - NH:
            assert w_min == pytest.approx(lab.min_free_width_m, abs=2e-3)
        elif family not in ("hump", "slope"):
            assert h_min == pytest.approx(lab.min_free_height_m, abs=2e-3)
        checked += 1
    assert checked >= 6


def test_box_labels_agree_with_the_collision_body():
    verdicts = []
    for seed in range(16):
        gen = tg.generate("box", seed, VEHICLE)
        world = World(gen.spec())
        lab = gen.label
        best = _best_clearance(world, lab.s_of_min_m)
        assert (best >= 0.0) == lab.passable, (seed, best, lab, gen.notes)
        if lab.passable:  # the label's free rectangle is there (with 4 cm or more a side)
            assert best >= min(lab.min_free_width_m - NW, lab.min_free_height_m - NH) / 2 - 0.02
        verdicts.append(lab.passable)
    assert True in verdicts and False in verdicts  # both kinds of box case were drawn and checked


def test_contraction_to_exactly_needed_plus_4cm_a_side_is_passable():
    gen = tg.contraction(0.04, vehicle=VEHICLE)
    lab = gen.label
    assert lab.passable
    assert lab.min_free_width_m == pytest.approx(NW + 0.08, abs=1e-9)
    world = World(gen.spec())
    assert world.cross_section_size(lab.s_of_min_m)[0] == pytest.approx(NW + 0.08)
    assert _measured_free_size(world, lab.s_of_min_m)[0] == pytest.approx(NW + 0.08, abs=1e-3)
    # Both narrowing ends lie within the 1 m narrow part around the tightest point.
    assert 1.2 + 0.5 < lab.s_of_min_m < 1.2 + 0.5 + 1.0


@pytest.mark.parametrize("clearance, passable", [(0.002, True), (-0.002, False)])
def test_contraction_label_flips_where_the_collision_body_starts_touching(clearance, passable):
    gen = tg.contraction(clearance, vehicle=VEHICLE)
    assert gen.label.passable is passable
    assert gen.label.min_free_width_m == pytest.approx(NW + 2 * clearance, abs=1e-9)
    best = _best_clearance(World(gen.spec()), gen.label.s_of_min_m)
    assert best == pytest.approx(clearance, abs=1e-3)


@pytest.mark.parametrize("margin, passable", [(0.006, True), (-0.006, False)])
def test_sloped_free_height_is_that_of_a_level_body(margin, passable):
    # A 20° slope whose perpendicular height leaves a level body `margin` of vertical room.
    th = math.radians(20.0)
    h = (NH + margin) * math.cos(th) + NW * math.sin(th)
    data = {"width_m": 0.8, "height_m": round(h, 6), "pieces": [
        {"kind": "straight", "length_m": 1.0}, {"kind": "sloped", "length_m": 2.0, "pitch_deg": 20.0},
        {"kind": "straight", "length_m": 1.0}]}
    lab = tg.passability(data, VEHICLE)
    assert lab.passable is passable
    assert lab.min_free_height_m == pytest.approx(NH + margin, abs=1e-5)
    assert 1.5 < lab.s_of_min_m < 2.5
    # The collision body, level at mid-slope: the best clearance is margin cos θ / 2 (either sign).
    best = _best_clearance(World(tunnels.tunnel_from_mapping(data)), 2.0)
    assert best == pytest.approx(margin * math.cos(th) / 2, abs=1e-3)
    assert (best >= 0) is passable


def test_boxes_in_a_user_file_count_over_the_body_reach():
    # A box on the floor leaving 0.10 m below the ceiling (the body needs 0.12 m): blocked,
    # and the tightest point is the middle of the box; lifting the ceiling by 4 cm frees it.
    base = {"width_m": 0.6, "pieces": [{"kind": "straight", "length_m": 4.0}],
            "boxes": [{"min_m": [2.0, -0.35, -0.05], "max_m": [2.2, 0.35, 0.5]}]}
    lab = tg.passability({**base, "height_m": 0.6}, VEHICLE)
    assert not lab.passable and lab.min_free_height_m == pytest.approx(0.10)
    assert lab.min_free_width_m == pytest.approx(0.6) and lab.s_of_min_m == pytest.approx(2.1)
    lab = tg.passability({**base, "height_m": 0.64}, VEHICLE)
    assert lab.passable and lab.min_free_height_m == pytest.approx(0.14)


def _run(*args):
    return subprocess.run([sys.executable, "-m", "dapcf.world", "generate", *args], capture_output=True, text=True,
                          env=dict(os.environ), timeout=120)


def test_cli_writes_a_file_dapcf_fly_loads(tmp_path):
    out = tmp_path / "t.yaml"
    r = _run("--family", "mixed", "--seed", "7", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["family"] == "mixed" and res["seed"] == 7 and res["out"] == str(out)
    for k in ("min_free_width_m", "min_free_height_m", "needed_width_m", "needed_height_m", "passable", "s_of_min_m"):
        assert k in res
    assert res == {**res, **tg.generate("mixed", 7).label.to_dict()}
    text = out.read_text()
    assert text.startswith("# Generated tunnel: family mixed, seed 7")
    assert f"# passable: {'yes' if res['passable'] else 'no'} (" in text
    _, cfg = fly.parse_args(["--tunnel-file", str(out)])
    world = cfg.world()
    assert world.tunnel_length == pytest.approx(res["length_m"], abs=1e-6)
    cfg.flight_params()
    # Same arguments, same bytes.
    again = tmp_path / "again.yaml"
    assert _run("--family", "mixed", "--seed", "7", "--out", str(again)).returncode == 0
    assert again.read_text() == text


@pytest.mark.parametrize("args, message", [
    (["--family", "spiral", "--seed", "1"], "--family: unknown family 'spiral'"),
    (["--family", "box", "--seed", "-3"], "--seed: must be in [0, 2^63)"),
    (["--family", "box", "--seed", "two"], "--seed: expected an integer"),
    (["--family", "box", "--seed", "1", "--out", "{tmp}/no/such/dir/t.yaml"], "--out: cannot write"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "t.yaml")]
    r = _run(*args)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dapcf.world: " + message), r.stderr
    assert not (tmp_path / "t.yaml").exists()


def test_generate_rejects_bad_arguments_in_python():
    with pytest.raises(ConfigError, match="unknown family"):
        tg.generate("spiral", 1)
    with pytest.raises(ConfigError, match="seed"):
        tg.generate("box", -1)
