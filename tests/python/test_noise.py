"""The planner-noise experiment: its flights, its paired statistics and its command line."""
import json

import pytest

from dapcf.experiments import cli, noise


def _result(tunnel, seed, variant, duration, success=True, v_max_mean=1.0):
    return {"spec": {"tunnel": tunnel, "seed": seed, "variant": variant},
            "metrics": {"success": success, "duration_s": duration, "v_max_mean_m_s": v_max_mean}}


def test_specs_pair_every_seed_with_a_perturbed_fixed_limit_and_the_adaptive_one():
    specs = noise.noise_specs(["straight", "curved"], 2, 7, 1.0, 1e-6)
    assert len(specs) == 2 * 2 * 3
    for tunnel in ("straight", "curved"):
        for seed in (7, 8):
            fixed, pert, adapt = [s for s in specs if s["tunnel"] == tunnel and s["seed"] == seed]
            assert (fixed["variant"], pert["variant"], adapt["variant"]) == noise.VARIANTS
            assert fixed["speed_policy"] == pert["speed_policy"] == "fixed"
            assert fixed["v_fixed_m_s"] == 1.0 and pert["v_fixed_m_s"] == pytest.approx(1.0 + 1e-6, rel=1e-12)
            assert pert["v_fixed_m_s"] != fixed["v_fixed_m_s"]
            assert adapt["speed_policy"] == "adaptive" and "v_fixed_m_s" not in adapt
            # Everything else is the same flight.
            assert {k: v for k, v in fixed.items() if k not in ("variant", "v_fixed_m_s")} == \
                   {k: v for k, v in pert.items() if k not in ("variant", "v_fixed_m_s")}


def test_noise_is_the_fixed_pairs_gap_and_the_effect_the_adaptive_minus_fixed_gap():
    rs = [_result("straight", 0, "fixed", 6.0, v_max_mean=1.0), _result("straight", 0, "fixed-perturbed", 6.3),
          _result("straight", 0, "adaptive", 8.0, v_max_mean=0.6),
          _result("straight", 1, "fixed", 6.2, v_max_mean=1.0), _result("straight", 1, "fixed-perturbed", 6.1),
          _result("straight", 1, "adaptive", 7.6, v_max_mean=0.7),
          # A failed perturbed flight drops seed 2 from the noise, not from the effect.
          _result("straight", 2, "fixed", 6.0, v_max_mean=1.0), _result("straight", 2, "fixed-perturbed", 9.0, False),
          _result("straight", 2, "adaptive", 7.0, v_max_mean=0.8)]
    r = noise.summarize_noise(rs)["straight"]
    assert r["seeds"] == 3 and r["successes"] == {"fixed": 3, "fixed-perturbed": 2, "adaptive": 3}
    assert r["noise_abs_duration_s"]["n"] == 2
    assert r["noise_abs_duration_s"]["mean"] == pytest.approx((0.3 + 0.1) / 2)
    assert r["noise_abs_duration_s"]["max"] == pytest.approx(0.3)
    assert r["effect_duration_s"]["n"] == 3
    assert r["effect_duration_s"]["mean"] == pytest.approx((2.0 + 1.4 + 1.0) / 3)
    assert r["effect_v_max_mean_m_s"]["mean"] == pytest.approx((-0.4 - 0.3 - 0.2) / 3)
    assert r["noise_over_effect"] == pytest.approx(0.2 / (4.4 / 3))
    lo, hi = r["effect_duration_s"]["ci95"]
    assert 1.0 <= lo <= hi <= 2.0
    assert r["noise_below_effect"]
    # Noise as large as the effect is reported as such.
    rs2 = [_result("curved", s, v, d) for s, (a, b, c) in enumerate([(6.0, 7.0, 6.5), (6.0, 5.0, 6.4)])
           for v, d in zip(noise.VARIANTS, (a, b, c))]
    r2 = noise.summarize_noise(rs2)["curved"]
    assert r2["noise_abs_duration_s"]["mean"] == pytest.approx(1.0)
    assert not r2["noise_below_effect"]


def test_markdown_names_the_command_and_every_tunnel():
    rs = [_result(t, 0, v, d) for t in ("straight", "sloped") for v, d in zip(noise.VARIANTS, (6.0, 6.1, 7.0))]
    summary = {"tunnels": noise.summarize_noise(rs),
               "meta": {"command": "python -m dapcf.experiments noise --trials 1", "flights": 6, "wall_s": 60.0,
                        "speed_m_s": 1.0, "epsilon": 1e-6, "git_commit": "abc", "cpu": "x"}}
    md = noise.noise_markdown(summary)
    assert "`python -m dapcf.experiments noise --trials 1`" in md
    assert "| straight | 1 / 1 / 1 of 1 |" in md and "| sloped |" in md
    assert "+0.10" in md and "+1.00" in md


@pytest.mark.parametrize("args, option", [(["--trials", "0"], "--trials"), (["--tunnels", "spiral"], "--tunnels"),
                                          (["--speed", "nan"], "--speed"), (["--epsilon", "0"], "--epsilon"),
                                          (["--epsilon", "0.5"], "--epsilon"), (["--workers", "0"], "--workers"),
                                          (["--bogus"], "unrecognized")])
def test_bad_arguments_give_one_line_and_exit_2(args, option, capsys):
    assert cli.main(["noise", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and option in err and err.startswith("dapcf.experiments noise:")


def test_noise_given_after_other_options_is_refused_by_name(capsys):
    assert cli.main(["--trials", "2", "noise"]) == 2
    assert "noise: give it first" in capsys.readouterr().err


def test_a_small_run_flies_the_three_variants(tmp_path, capsys):
    assert cli.main(["noise", "--trials", "1", "--tunnels", "straight", "--workers", "1", "--no-progress",
                     "--json", "--out", str(tmp_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    r = res["tunnels"]["straight"]
    assert r["seeds"] == 1 and r["successes"]["fixed"] == 1
    assert res["meta"]["flights"] == 3 and res["meta"]["epsilon"] == 1e-6
    assert (tmp_path / "noise.md").read_text().startswith("## Planner noise")
    rows = (tmp_path / "noise.csv").read_text().splitlines()
    assert len(rows) == 4 and "variant" in rows[0]
    # The adaptive limit is lower than the fixed 1.0 m/s on average in this tunnel (its risk
    # function binds), so the effect has a sign; the noise is a magnitude.
    assert r["effect_v_max_mean_m_s"]["mean"] < 0.0
    assert r["noise_abs_duration_s"]["mean"] >= 0.0
