"""The parameter sweep: its grid, its checks before any flight, its summary and one real flight."""
import json

import pytest

from dapcf.experiments import cli, sweep


def test_a_set_is_a_dotted_path_and_its_values():
    assert sweep.parse_set("sim.aero.buffet_lateral=0.3, 0.6,1") == ("sim.aero.buffet_lateral", [0.3, 0.6, 1.0])
    assert sweep.parse_set("observer_accel_correction=true,false") == ("observer_accel_correction", [True, False])
    for bad in ("sim.aero.buffet_lateral", "=1", "a..b=1", "a.b=x", "a.b=nan", "a.b=inf"):
        with pytest.raises(cli.UsageError):
            sweep.parse_set(bad)


def test_the_grid_is_every_combination_flown_in_every_tunnel_and_seed():
    sets = [("sim.aero.buffet_lateral", [0.3, 0.6]), ("sim.aero.recirculation_speed_m_s", [1.0, 2.0, 4.0])]
    specs = sweep.sweep_specs(sets, ["straight", "curved"], 2, 5)
    assert len(specs) == 2 * 3 * 2 * 2
    combos = {s["combination"] for s in specs}
    assert len(combos) == 6
    s = specs[0]
    assert s["params"] == {"sim": {"aero": {"buffet_lateral": 0.3, "recirculation_speed_m_s": 1.0}}}
    assert s["speed_policy"] == "adaptive" and s["controller"] == "mdnmpc-indi"
    assert sorted({(x["tunnel"], x["seed"]) for x in specs}) == [("curved", 5), ("curved", 6), ("straight", 5), ("straight", 6)]


def test_summary_counts_failures_apart_from_the_means():
    def r(combo, ok, lat, collided=False):
        return {"spec": {"combination": json.dumps(combo), "tunnel": "straight"},
                "metrics": {"success": ok, "collided": collided, "lateral_error_max_m": lat,
                            "min_clearance_m": 0.05, "duration_s": 6.0}}
    rows = sweep.summarize_sweep([r({"a": 1}, True, 0.02), r({"a": 1}, True, 0.04), r({"a": 1}, False, 0.2, True),
                                  r({"a": 2}, True, 0.05)])
    a1, a2 = rows
    assert a1["combination"] == {"a": 1} and a1["flights"] == 3 and a1["successes"] == 2 and a1["collisions"] == 1
    assert a1["lateral_error_max_m"]["mean"] == pytest.approx(0.03)  # the failed flight is not in the mean
    lo, hi = a1["success_ci95"]
    assert 0.0 < lo < 2 / 3 < hi < 1.0
    assert a2["successes"] == 1 and a2["lateral_error_max_m"]["mean"] == pytest.approx(0.05)


@pytest.mark.parametrize("args, text", [([], "--set: give at least one"),
                                        (["--set", "sim.aero.nosuch=1"], "unknown field"),
                                        (["--set", "sim.aero.buffet_lateral=-1"], "buffet_lateral"),
                                        (["--set", "a.b=1", "--set", "a.b=2"], "each field once"),
                                        (["--set", "mass=" + ",".join(str(i) for i in range(65))], "at most 64"),
                                        (["--set", "sim.aero.buffet_lateral=0.3", "--tunnels", "spiral"], "--tunnels"),
                                        (["--set", "sim.aero.buffet_lateral=0.3", "--trials", "0"], "--trials")])
def test_bad_arguments_give_one_line_and_exit_2(args, text, capsys):
    assert cli.main(["sweep", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and text in err and err.startswith("dapcf.experiments sweep:")


def test_a_value_reaches_the_flight(tmp_path, capsys):
    # Buffeting off against on, the same seed: the lateral error must differ (the value is flown).
    assert cli.main(["sweep", "--set", "sim.aero.buffet_lateral=0,0.6", "--trials", "1", "--workers", "1",
                     "--no-progress", "--json", "--out", str(tmp_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    off, on = res["rows"]
    assert off["combination"] == {"sim.aero.buffet_lateral": 0.0} and on["combination"] == {"sim.aero.buffet_lateral": 0.6}
    assert off["lateral_error_max_m"]["mean"] != on["lateral_error_max_m"]["mean"]
    assert (tmp_path / "sweep.md").read_text().startswith("## Parameter sweep")
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 3


def test_a_path_inside_another_sets_value_is_refused():
    assert sweep.combination_params({"sim.aero.buffet_lateral": 0.3, "sim.aero.speed_exp": 1.0}) == \
        {"sim": {"aero": {"buffet_lateral": 0.3, "speed_exp": 1.0}}}
    for combo in ({"mass": 1.0, "mass.x": 2.0}, {"a.b": 1.0, "a": 2.0}):
        with pytest.raises(cli.UsageError):
            sweep.combination_params(combo)
