"""python -m dapcf.experiments suite: outcome classification from flight summaries, per-family
aggregation (counts, rates against the right denominators, intervals), the markdown section,
one-line usage errors and a small real run."""
import json

import pytest

from dapcf.experiments import cli, suite
from dapcf.experiments.stats import wilson_ci


def _m(family, passable, reason, success=False, collided=False, refused=False, speed=None, clearance=0.05):
    return {"family": family, "passable": passable, "reason": reason, "success": success, "collided": collided,
            "refused": refused, "avg_speed_m_s": speed, "min_clearance_m": -0.01, "min_clearance_flying_m": clearance}


OK = "mission complete"
REFUSED = "refused: no passage: free width 0.300 m, needs 0.410 m"


@pytest.mark.parametrize("m, outcome", [
    (_m("bend", True, OK, success=True), "success"),
    # A contact wins over everything, also during a refusal's back-off.
    (_m("box", False, "collision at (1.0, 0.2, 0.3), penetration 0.002 m", collided=True, refused=True), "collision"),
    (_m("box", False, REFUSED, refused=True), "refused"),
    (_m("box", False, "mission time limit 60.000000 s", refused=True), "timeout"),
    (_m("hump", True, "mission time limit 60.000000 s"), "timeout"),
    (_m("slope", True, "landed without reaching the goal"), "other"),
    # The refusal flag alone (no refusal landing) is not a safe refusal.
    (_m("box", False, "emergency descent: odometry lost", refused=True), "other"),
])
def test_outcome_from_the_summary(m, outcome):
    assert suite.classify(m) == outcome


def test_aggregation_per_family_and_overall():
    flights = [
        _m("contraction", True, OK, success=True, speed=0.4, clearance=0.03),
        _m("contraction", True, OK, success=True, speed=0.6, clearance=0.02),
        _m("contraction", True, REFUSED, refused=True, clearance=0.04),          # a false refusal
        _m("box", False, REFUSED, refused=True, clearance=0.10),
        _m("box", False, "collision at (2, 0, 0.3), penetration 0.001 m", collided=True, clearance=-0.001),
        _m("box", True, "mission time limit 60.000000 s", clearance=0.08),
        _m("box", True, OK, success=True, speed=0.5, clearance=0.06),
    ]
    results = [{"spec": {"kind": "generated", "family": m["family"], "tunnel_seed": i, "seed": i},
                "metrics": {**m, "outcome": suite.classify(m)}} for i, m in enumerate(flights)]
    s = suite.summarize_suite(results)
    assert list(s["families"]) == ["contraction", "box"]  # the generator's order
    c, b, a = s["families"]["contraction"], s["families"]["box"], s[suite.OVERALL]
    assert (c["tunnels"], c["passable"], c["success"], c["refused"], c["collisions"], c["timeouts"]) == (3, 3, 2, 1, 0, 0)
    assert c["refused_passable"] == 1 and c["refused_impassable"] == 0 and c["refusal_rate"] is None
    assert c["success_rate"] == pytest.approx(2 / 3) and c["success_ci95"] == wilson_ci(2, 3)
    assert c["mean_speed_m_s"] == pytest.approx(0.5)
    assert c["min_clearance_in_tunnel_m"] == pytest.approx(0.02)
    assert (b["tunnels"], b["passable"], b["success"], b["refused"], b["collisions"], b["timeouts"]) == (4, 2, 1, 1, 1, 1)
    # success over the passable tunnels, correct refusals over the impassable ones, collisions over all
    assert b["success_rate"] == pytest.approx(0.5) and b["refusal_rate"] == pytest.approx(0.5)
    assert b["collision_rate"] == pytest.approx(0.25) and b["collision_ci95"] == wilson_ci(1, 4)
    assert b["min_clearance_in_tunnel_m"] == pytest.approx(-0.001)
    assert b["min_clearance_in_tunnel_success_m"] == pytest.approx(0.06)
    assert b["failure_reasons"] == ["collision", "mission time limit 60.000000 s", "refused: no passage"]
    assert (a["tunnels"], a["passable"], a["success"], a["refused"], a["collisions"], a["timeouts"], a["other"]) == \
        (7, 5, 3, 2, 1, 1, 0)
    assert a["success_passable"] == 3 and a["success_ci95"] == wilson_ci(3, 5)
    assert a["mean_speed_m_s"] == pytest.approx(0.5)
    assert len(s["flights"]) == 7 and s["flights"][4]["outcome"] == "collision"
    md = suite.suite_markdown({**s, "meta": {"command": "python -m dapcf.experiments suite --tunnels 7",
                                              "flights": 7, "wall_s": 60.0}})
    lines = {ln.split(" | ")[0].strip("| "): ln for ln in md.splitlines() if ln.startswith("| ")}
    assert "python -m dapcf.experiments suite --tunnels 7" in md
    assert lines["contraction"].split(" | ")[3].startswith("2/3 [")
    assert lines["box"].split(" | ")[4].startswith("1/2 [")
    assert lines["**all**"].split(" | ")[1:3] == ["7", "5"]


def test_tasks_cover_every_family_with_consecutive_seeds():
    specs = suite.suite_specs(9, 1000)
    from dapcf.tunnel_generator import FAMILIES
    assert [s["family"] for s in specs] == list(FAMILIES) + list(FAMILIES[:2])
    assert [s["tunnel_seed"] for s in specs] == list(range(1000, 1009)) == [s["seed"] for s in specs]
    c = suite.contraction_specs(3, 5, 0.05)
    assert [s["seed"] for s in c] == [5, 6, 7] and suite.family_of(c[0]) == "contraction-5cm"


@pytest.mark.parametrize("argv, msg", [
    (["--tunnels", "0"], "--tunnels: must be ≥ 1"),
    (["--families", "box,spiral"], "--families: unknown family 'spiral'"),
    (["--contraction", "0.5"], "--contraction: must be in (0, 0.2) m"),
    (["--params", "/no/such/file.yaml"], "--params:"),
])
def test_bad_options_are_one_line_errors(argv, msg, capsys):
    assert cli.main(["suite", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err


def test_small_suite_flies_and_reports(tmp_path, capsys):
    """Two generated tunnels flown for real: a bend (seed 3) and a contraction (seed 4)."""
    argv = ["suite", "--tunnels", "2", "--seed", "3", "--families", "bend,contraction", "--workers", "1",
            "--no-progress", "--json", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    js = json.loads(capsys.readouterr().out)
    assert list(js["families"]) == ["contraction", "bend"]
    for fam in ("contraction", "bend"):
        f = js["families"][fam]
        assert f["tunnels"] == 1 and f["passable"] == 1
        assert f["success"] + f["refused"] + f["collisions"] + f["timeouts"] + f["other"] == 1
    assert js["all"]["tunnels"] == 2
    assert {r["outcome"] for r in js["flights"]} <= set(suite.OUTCOMES)
    assert (tmp_path / "suite.md").read_text().startswith("## Generated tunnels (suite)")
    assert len((tmp_path / "suite.csv").read_text().splitlines()) == 3


def test_lateral_figures_measure_across_the_section():
    """Errors along the tunnel do not count; across it they do, inside the tunnel only."""
    import numpy as np
    tunnel = {"name": "t", "width_m": 0.6, "height_m": 0.6, "heading_deg": 90.0,
              "pieces": [{"kind": "straight", "length_m": 2.0}]}  # along +y: lateral is -x
    s = np.array([np.nan, -0.2, 0.5, 1.0, 1.5, 2.5])
    ref = np.stack([np.array([0.0, 0.0, 0.0, 0.01, 0.0, 0.0]), s, np.full(6, 0.3)], axis=1)
    true = ref + np.array([[0.5, 0, 0], [0.5, 0, 0], [0.0, 0.08, 0], [0.02, 0, 0], [-0.03, 0.05, 0], [0.4, 0, 0]])
    ref[0, 1] = 0.0
    f = suite.lateral_figures({"tunnel_s_m": s, "p_true": true, "p_ref": ref}, tunnel)
    assert f["max_lateral_error_m"] == pytest.approx(0.03)
    assert f["max_reference_offset_m"] == pytest.approx(0.01)
    none = suite.lateral_figures({"tunnel_s_m": s[:2], "p_true": true[:2], "p_ref": ref[:2]}, tunnel)
    assert none == {"max_lateral_error_m": None, "max_reference_offset_m": None, "min_clearance_flying_m": None}
    # The smallest clearance inside the tunnel before the landing (touchdown is floor contact).
    from dapcf._core import MissionPhase
    phase = np.array([int(MissionPhase.traverse)] * 4 + [int(MissionPhase.land), int(MissionPhase.traverse)])
    clear = np.array([-0.5, -0.4, 0.05, 0.03, -0.001, -0.3])
    f = suite.lateral_figures({"tunnel_s_m": s, "p_true": true, "p_ref": ref, "phase": phase, "clearance_m": clear},
                              tunnel)
    assert f["min_clearance_flying_m"] == pytest.approx(0.03)


def test_a_blocked_tunnel_is_refused_safely_exit_1(tmp_path):
    """A generated box tunnel whose gap is narrower than the vehicle: dapcf.fly refuses the
    passage (exit status 1, the refusal as reason) and nothing touches."""
    import subprocess
    import sys

    from dapcf import tunnel_generator as tg
    gen = tg.generate("box", 1026)
    assert not gen.label.passable
    path = tg.write(gen, tmp_path / "blocked.yaml")
    r = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel-file", str(path), "--seed", "1026", "--json",
                        "--log", str(tmp_path / "f.mcap")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr
    out = json.loads(r.stdout)
    assert out["refused"] and not out["collided"] and not out["success"]
    assert out["reason"].startswith("refused: no passage: free width ")
    assert suite.classify(out) == "refused"
