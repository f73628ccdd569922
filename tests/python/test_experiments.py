"""python -m dapcf.experiments: trajectories, short hover flights per controller, JSON keys,
CSV/markdown/figure outputs, Dask LocalCluster vs local run, one-line usage errors."""
import copy
import csv
import json
import math

import numpy as np
import pytest

from dapcf.experiments import batches, cli, report, trajectories as T
from dapcf.experiments.batches import ODOMETRY_JSON_KEYS as ODOMETRY_KEYS
from dapcf.experiments.runner import Runner
from dapcf.experiments.tasks import run_task, task_key, tracking_metrics

SHORT_HOVER_S = 1.0


def hover_spec(controller, seed=0, height=0.2, series=False):
    return {"kind": "tracking", "experiment": "hover", "height_m": height, "duration_s": SHORT_HOVER_S,
            "controller": controller, "seed": seed, "series": series}


# --- trajectories ------------------------------------------------------------------------------

def _sample(traj, dt=0.005):
    ts = np.arange(traj.start_time, traj.end_time, dt)
    f = [traj.sample(t) for t in ts]
    return ts, np.array([x.p for x in f]), np.array([x.v for x in f]), np.array([x.a for x in f])


def test_quintic_piece_matches_end_conditions():
    from dapcf._core import quintic_piece
    rng = np.random.default_rng(1)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 3))
    T_ = 0.7
    piece = quintic_piece(p0, v0, a0, p1, v1, a1, T_)
    assert piece.duration_s == T_
    c = np.asarray(piece.coeffs)
    powers = T_ ** np.arange(6)
    d1 = np.array([0, 1, 2 * T_, 3 * T_**2, 4 * T_**3, 5 * T_**4])
    d2 = np.array([0, 0, 2, 6 * T_, 12 * T_**2, 20 * T_**3])
    np.testing.assert_allclose(c @ powers, p1, atol=1e-12)
    np.testing.assert_allclose(c @ d1, v1, atol=1e-11)
    np.testing.assert_allclose(c @ d2, a1, atol=1e-10)
    np.testing.assert_allclose(c[:, 0], p0)
    np.testing.assert_allclose(c[:, 1], v0)
    np.testing.assert_allclose(c[:, 2], 0.5 * a0)


def test_circle_trajectory_is_the_papers():
    tr = T.circle_trajectory()
    ts, p, v, a = _sample(tr.trajectory)
    assert p[0, 2] == pytest.approx(0.10) and p[-1, 2] == pytest.approx(0.85)
    laps = (ts >= tr.measure_from_s) & (ts <= tr.measure_to_s)
    np.testing.assert_allclose(np.linalg.norm(p[laps, :2], axis=1), 2.0, atol=1e-4)   # 4 × 4 m circle
    np.testing.assert_allclose(p[laps, 2], 0.85, atol=1e-9)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(1.0, abs=0.01)
    assert np.linalg.norm(a, axis=1).max() <= 4.0 + 1e-6
    np.testing.assert_allclose(v[0], 0, atol=1e-9)
    # The path keeps clear of the boxes of the circle-room scene (collision radius 0.195 m).
    from dapcf.tunnels import make_world

    w = make_world(scene="circle-room")
    d = w.signed_distance_batch(p[laps])
    assert d.min() > 0.195


def test_lemniscate_trajectory_is_the_papers():
    tr = T.lemniscate_trajectory()
    ts, p, v, a = _sample(tr.trajectory)
    assert p[:, 0].min() == pytest.approx(-4.0, abs=1e-3) and p[:, 0].max() == pytest.approx(4.0, abs=1e-3)
    assert p[:, 1].min() == pytest.approx(-2.0, abs=1e-3) and p[:, 1].max() == pytest.approx(2.0, abs=1e-3)
    assert p[:, 2].min() == pytest.approx(0.3, abs=1e-3) and p[:, 2].max() == pytest.approx(0.9, abs=1e-3)
    np.testing.assert_allclose(p[0], [4, 0, 0.6], atol=1e-12)
    # The path crosses the fan jet of the lemniscate-room scene (on its axis at the crossing).
    crossing = np.linalg.norm(p[:, :2], axis=1) < 0.05
    assert crossing.any()
    np.testing.assert_allclose(p[crossing, 2], 0.6, atol=0.05)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(5.0, abs=0.02)
    assert np.linalg.norm(a, axis=1).max() <= 8.0 + 1e-6


def test_tracking_metrics_measure_the_window():
    t = np.arange(0, 1.0, 0.01)
    n = len(t)
    z = np.zeros((n, 3))
    p_true = z.copy()
    p_true[:, 0] = np.where(t < 0.5, 1.0, 0.1)      # 1 m off before the window, 0.1 m inside
    tel = {"t_s": t, "p_true": p_true, "p_ref": z, "v_true": z, "v_ref": z, "f_hat_W": z + [0, 0, 2.0],
           "tau_hat_B": z, "f_true_W": z}
    m = tracking_metrics(tel, 0.5, 1.0)
    assert m["rmse_m"] == pytest.approx(0.1) and m["max_error_m"] == pytest.approx(0.1)
    assert m["mean_f_hat_z_N"] == pytest.approx(2.0)


# --- flights -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_hovers():
    return {c: run_task(hover_spec(c)) for c in ("mdnmpc", "mdnmpc-indi")}


@pytest.mark.parametrize("controller", ["mdnmpc", "mdnmpc-indi"])
def test_short_hover_per_controller(short_hovers, controller):
    m = short_hovers[controller]["metrics"]
    assert m["completed"] and not m["collided"]
    assert 0.0 < m["mean_error_m"] < 0.2
    # Ground effect at 0.2 m pushes up; the observer sees it whichever controller flies.
    assert m["mean_f_true_z_N"] > 0.3
    assert m["mean_f_hat_z_N"] == pytest.approx(m["mean_f_true_z_N"], abs=0.4)


def test_indi_lowers_the_hover_error(short_hovers):
    assert short_hovers["mdnmpc-indi"]["metrics"]["mean_error_m"] < short_hovers["mdnmpc"]["metrics"]["mean_error_m"]


def test_task_is_reproducible(short_hovers):
    again = run_task(hover_spec("mdnmpc-indi"))
    a, b = dict(again["metrics"]), dict(short_hovers["mdnmpc-indi"]["metrics"])
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_runner_shares_identical_tasks():
    calls = []

    def fake(spec):
        calls.append(spec)
        return {"spec": spec, "metrics": {"x": spec["seed"]}, **({"series": 1} if spec.get("series") else {})}

    specs = [hover_spec("mdnmpc", 0), hover_spec("mdnmpc", 1), dict(hover_spec("mdnmpc", 0), series=True)]
    out = Runner(workers=1, progress=False, task_fn=fake).run(specs)
    assert len(calls) == 2 and calls[0]["series"]           # the shared task produces the series
    assert [r["metrics"]["x"] for r in out] == [0, 1, 0]
    assert task_key(specs[0]) == task_key(specs[2]) != task_key(specs[1])


def _strip_wall(results):
    out = copy.deepcopy(results)
    for r in out:
        r["metrics"].pop("wall_s", None)
    return out


def test_dask_local_cluster_gives_the_local_results():
    distributed = pytest.importorskip("dask.distributed")
    specs = [hover_spec("mdnmpc-indi", seed=3, height=0.6), hover_spec("mdnmpc", seed=4, height=1.0)]
    local = Runner(workers=1, progress=False).run(specs)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, host="127.0.0.1", protocol="tcp",
                                  dashboard_address=None) as cluster:
        with Runner(scheduler=cluster.scheduler_address, progress=False) as r:
            remote = r.run(specs)
    assert _strip_wall(remote) == _strip_wall(local)


# --- CLI ---------------------------------------------------------------------------------------

def test_cli_hover_json_csv_markdown(tmp_path, capsys):
    rc = cli.main(["hover", "--trials", "1", "--hover-seconds", str(SHORT_HOVER_S), "--workers", "1",
                   "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js.pop("perception") == "ideal"
    assert set(js) == {"0.2", "0.6", "1.0"}
    for v in js.values():
        assert set(v) == {"mdnmpc_error_m", "mdnmpc_error_ci95", "mdnmpc_failures", "indi_error_m", "indi_error_ci95",
                          "indi_failures", "force_z_N"}
        for k in ("mdnmpc_error_m", "indi_error_m", "force_z_N"):
            if v[k] is not None:  # None: every trial of that controller crashed (counted in *_failures)
                assert isinstance(v[k], float) and math.isfinite(v[k])
        for c in ("mdnmpc", "indi"):
            if v[f"{c}_error_m"] is not None:
                lo, hi = v[f"{c}_error_ci95"]
                assert lo <= v[f"{c}_error_m"] <= hi
    rows = list(csv.DictReader(open(tmp_path / "hover.csv")))
    assert len(rows) == 6 and {r["controller"] for r in rows} == {"mdnmpc", "mdnmpc-indi"}
    md = (tmp_path / "results.md").read_text()
    assert "Hover" in md and "0.042 → 0.013" in md          # our numbers beside the paper's
    assert (tmp_path / "figures" / "hover.png").stat().st_size > 10_000


def _fake_results(specs):
    out = []
    for s in specs:
        m = {"success": s["seed"] % 2 == 0, "collided": s["seed"] % 2 == 1, "duration_s": 7.0, "avg_speed_m_s": 0.5,
             "max_speed_m_s": 1.0, "avg_disturbance": 1.5, "min_clearance_m": 0.05, "reason": "x",
             "rmse_m": 0.05, "max_error_m": 0.1, "max_vel_error_m_s": 0.2, "mean_f_hat_N": 1.0, "completed": True,
             "odometry_error_rms_m": 0.002 + 0.001 * (s["seed"] % 2), "odometry_error_max_m": 0.01,
             "degenerate_time_fraction": 0.0}
        r = {"spec": {k: v for k, v in s.items() if k != "reference"}, "metrics": m}
        if s.get("reference"):
            r["reference"] = {"t_s": [0.0, 0.01], "p": [[0, 0, 0]] * 2, "v": [[0, 0, 0]] * 2, "a": [[0, 0, 0]] * 2}
        out.append(r)
    return out


def test_json_keys_of_every_experiment():
    class Fake:
        def run(self, specs, desc=""):
            return _fake_results(specs)

    res = cli.run_batch(["circle", "lemniscate", "tunnels", "ablation"], 2, 0, Fake())
    js = {n: batches.SUMMARIZE[n](res[n])["json"] for n in res}
    for n in ("circle", "lemniscate"):
        assert set(js[n]) == {"mdnmpc", "mdnmpc_indi"}
        for v in js[n].values():
            assert set(v) == {"rmse_m", "rmse_ci95", "max_error_m", "max_vel_error_m_s", "max_vel_error_ci95", "failures"}
            assert v["failures"] == 1  # the collided seed is counted, not averaged
    assert set(js["tunnels"]) == {"straight", "sloped", "curved"}
    for v in js["tunnels"].values():
        assert set(v) == {"success_rate", "success_ci95", "avg_disturbance", "avg_disturbance_ci95", "avg_speed_m_s",
                          "avg_speed_ci95", "max_speed_m_s", "duration_s", "duration_ci95",
                          "min_clearance_in_tunnel_m", "lateral_error_max_m", "lateral_error_max_ci95",
                          "vertical_error_max_m", "vertical_error_max_ci95", "time_to_exit_s", "time_to_exit_ci95",
                          "trials"} | set(ODOMETRY_KEYS)
        assert v["success_rate"] == pytest.approx(0.5)    # seeds 0, 1: one success
        # The odometry means are over every flight, the failed one too (seed 1: 0.003 m)
        assert v["odometry_error_rms_m"] == pytest.approx(0.0025)
        assert v["odometry_error_rms_ci95"] == pytest.approx([0.002, 0.003])
        lo, hi = v["success_ci95"]
        assert 0.0 < lo < 0.5 < hi < 1.0                  # Wilson: one of two is far from certain
    assert set(js["ablation"]) == {"straight", "sloped", "curved"}
    for per in js["ablation"].values():
        assert set(per) == {"adaptive", "fixed-0.3", "fixed-0.6", "fixed-1.0", "fixed-1.5", "fixed-2.0",
                            "paper-weights", "no-indi", "mdnmpc-integral", "se3-tuned", "se3-integral", "pid-cascade",
                            "se3-baseline"}
        # A row per controller, each named.
        assert {v["controller"] for v in per.values()} >= {"mdnmpc-indi", "mdnmpc", "mdnmpc-integral", "se3-tuned",
                                                          "se3-integral", "pid-cascade"}
        for v in per.values():
            assert set(v) == {"controller", "success_rate", "success_ci95", "collision_rate", "collision_ci95",
                              "duration_s", "duration_ci95", "min_clearance_in_tunnel_m", "tracking_rmse_m",
                              "lateral_error_max_m", "vertical_error_max_m", "time_to_exit_s", "trials"} | set(ODOMETRY_KEYS)
            assert v["collision_rate"] == pytest.approx(0.5)
    # The SE3 baseline flies the adaptive flights' references: one per tunnel and seed.
    se3 = [r for r in res["ablation"] if r["spec"]["kind"] == "se3"]
    assert len(se3) == 6
    # The ablation table shows the speed actually flown beside the policy's limit.
    md = report.md_ablation(batches.SUMMARIZE["ablation"](res["ablation"]))
    assert "| max speed [m/s] |" in md and "| fixed-1.5 | mdnmpc-indi | 1/2 [9–91 %] | 50 % | 7.00 [7.00, 7.00] | 0.50 | 1.00 |" in md


@pytest.mark.parametrize("argv, msg", [
    (["bogus"], "invalid choice"),
    (["hover", "--trials", "0"], "--trials"),
    (["hover", "--workers", "0"], "--workers"),
    (["hover", "--seed", "-1"], "--seed"),
    (["hover", "--hover-seconds", "nan"], "--hover-seconds"),
    (["hover", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "exclude"),
    (["hover", "--trials", "x"], "invalid int"),
])
def test_bad_options_are_one_line_errors(argv, msg, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1 and err.startswith("dapcf.experiments: ")


def test_report_reduction_sign():
    assert report._reduction(0.05, 0.03) == "−40 %"
    assert report._reduction(0.03, 0.06) == "+100 %"


def test_lidar_off_leaves_a_tracking_flight_unchanged(short_hovers):
    # Tracking tasks fly without the LiDAR (the map is unused); with it the flight is identical.
    spec = dict(hover_spec("mdnmpc-indi"), params={"sim": {"lidar_enabled": True}})
    a = dict(run_task(spec)["metrics"])
    b = dict(short_hovers["mdnmpc-indi"]["metrics"])
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def _line_reference(tunnel):
    """Take-off then a rest-to-rest line along the axis to the goal, sampled at 100 Hz."""
    from dapcf._core import FlightSystem, PolynomialTrajectory
    from dapcf.fly import FlightConfig

    cfg = FlightConfig(tunnel=tunnel)
    fs = FlightSystem(cfg.world(), cfg.flight_params())
    a, b, g = (np.asarray(x) for x in (fs.takeoff_W, fs.start_W, fs.goal_W))
    traj = PolynomialTrajectory([T.rest_to_rest_piece(a, b, 2.0), T.rest_to_rest_piece(b, g, 10.0)], 0.0, 0.0)
    ts = np.arange(0.0, traj.end_time + 1e-9, 0.01)
    f = [traj.sample(t) for t in ts]
    return {"t_s": ts.tolist(), "p": [list(x.p) for x in f], "v": [list(x.v) for x in f], "a": [list(x.a) for x in f],
            "yaw_rad": 0.0}


def test_se3_baseline_flies_a_reference_in_calm_air():
    # Without the near-wall aerodynamics RotorPy's SE3 controller, configured for our vehicle
    # and rotor order, follows the line through the straight tunnel (a wrong rotor order or yaw
    # sign would diverge or collide). The nominal plant: SE3 has no integral action, so a drawn
    # plant's thrust error (a few %) sits in its altitude error (0.16 m with `typical`, seed 0).
    spec = {"kind": "se3", "tunnel": "straight", "seed": 0, "reference": _line_reference("straight"),
            "realisation": "exact", "params": {"sim": {"aero_enabled": False}}}
    m = run_task(spec)["metrics"]
    assert m["success"], m["reason"]
    assert m["max_tracking_error_m"] < 0.08   # RotorPy default gains, no jerk feed-forward
    # Traverse time ≈ the reference's own time from the entry (x = 0) to the exit (x = 3.6 m).
    ref = spec["reference"]
    x = np.asarray(ref["p"])[:, 0]
    t = np.asarray(ref["t_s"])
    expected = t[np.argmax(x >= 3.6)] - t[np.argmax(x >= 0.0)]
    assert m["duration_s"] == pytest.approx(expected, abs=0.15)


def test_report_is_written_whole_from_the_run():
    """results.md is generated, never edited: the same results give the same file, its findings
    quote the run's own numbers (with intervals) and its header says how it was made."""
    class Fake:
        def run(self, specs, desc=""):
            return _fake_results(specs)

    res = cli.run_batch(["tunnels", "ablation"], 2, 0, Fake())
    summaries = {n: batches.SUMMARIZE[n](res[n]) for n in res}
    meta = {"command": "python -m dapcf.experiments all --trials 2", "trials": 2, "seed": 0, "wall_s": 60.0,
            "flights": 10, "runner": "1 local worker(s)", "notes": cli.NOTES, **report.provenance()}
    a, b = report.markdown(summaries, meta, {}), report.markdown(summaries, meta, {})
    assert a == b
    assert f"Commit `{meta['git_commit']}`" in a and "CPU" in a
    found = report.findings(summaries)
    assert any(f.startswith("Ablation, straight: adaptive 1/2 [9–91 %], 7.00 [7.00, 7.00] s") for f in found)
    assert "## Findings (from this run's numbers)" in a
    # Changing a flight changes the findings: they are computed, not written.
    res["ablation"][0]["metrics"]["duration_s"] = 9.0
    again = report.findings({"ablation": batches.SUMMARIZE["ablation"](res["ablation"])})
    assert again != [f for f in found if f.startswith("Ablation")]


class _TwoPlants:
    """A runner whose hovers are worse, and INDI's gain smaller, with the `typical` plant:
    exact MDNMPC 0.04 → INDI 0.01 m (−75 %), typical 0.05 → 0.025 m (−50 %)."""

    def __init__(self, *args, **kwargs):
        self.workers = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, specs, desc=""):
        out = _fake_results(specs)
        for r in out:
            typical = r["spec"].get("realisation") == "typical"
            indi = r["spec"].get("controller") == "mdnmpc-indi"
            err = {(False, False): 0.04, (False, True): 0.01, (True, False): 0.05, (True, True): 0.025}[(typical, indi)]
            r["metrics"].update({"mean_error_m": err, "std_error_m": 0.001, "max_error_m": 2 * err,
                                 "mean_f_hat_z_N": 1.0, "mean_tau_hat_Nm": 0.01, "mean_f_true_z_N": 1.0,
                                 "lateral_error_max_m": 3 * err, "vertical_error_max_m": err, "time_to_exit_s": 9.0})
        return out


def test_a_second_plant_is_reported_beside_the_first(tmp_path, capsys, monkeypatch):
    """--compare-realisation flies the same batch with the other profile: its figures stand beside
    the main ones in results.md, the JSON and the CSVs, and the findings say how much of INDI's
    hover gain each plant keeps against the paper's range."""
    monkeypatch.setattr(cli, "Runner", _TwoPlants)
    rc = cli.main(["all", "--trials", "2", "--realisation", "typical", "--compare-realisation", "exact",
                   "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["comparison"]["realisation"] == "exact"
    assert js["hover"]["0.2"]["indi_error_m"] == pytest.approx(0.025)
    assert js["comparison"]["hover"]["0.2"]["indi_error_m"] == pytest.approx(0.01)
    assert js["tunnels"]["straight"]["lateral_error_max_m"] == pytest.approx(0.03 * 2.5)
    rows = list(csv.DictReader(open(tmp_path / "hover-exact.csv")))
    assert {r["realisation"] for r in rows} == {"exact"}
    md = (tmp_path / "results.md").read_text()
    assert "## The plant: `typical` beside `exact`" in md
    assert "| height | MDNMPC (typical) | MDNMPC (exact) |" in md
    found = [f for f in report.findings({"hover": batches.SUMMARIZE["hover"](_TwoPlants().run(
        batches.hover_specs(2, 0)))}) if f.startswith("INDI")]
    assert not found  # without a second plant there is no comparison finding
    line = next(l for l in md.splitlines() if l.startswith("- INDI's hover error reduction"))
    assert "50 %, 50 %, 50 % with the `typical` plant, 75 %, 75 %, 75 % with the `exact` plant" in line
    assert "3/3 (typical) and 0/3 (exact)" in line


def test_compare_realisation_errors_name_the_option(capsys):
    assert cli.main(["hover", "--compare-realisation", "nonesuch"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dapcf.experiments: --compare-realisation:") and err.count("\n") == 1
    assert cli.main(["hover", "--realisation", "exact", "--compare-realisation", "exact"]) == 2
    assert "the same profile" in capsys.readouterr().err
    assert cli.main(["faults", "--compare-realisation", "exact"]) == 2
    assert "not with the faults experiment" in capsys.readouterr().err


# --- perception --------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, msg", [
    (["tunnels", "--perception", "perfect"], "--perception: invalid choice"),
    (["tunnels", "--compare-perception", "perfect"], "--compare-perception: invalid choice"),
    (["tunnels", "--compare-perception", "ideal"], "the same setting as --perception"),
    (["tunnels", "--perception", "realistic", "--compare-perception", "realistic"], "the same setting"),
    (["tunnels", "--compare-perception", "realistic", "--compare-realisation", "exact"], "exclude each other"),
    (["faults", "--compare-perception", "realistic"], "not with the faults experiment"),
    (["faults", "--perception", "realistic"], "--perception: not with the faults experiment"),
])
def test_perception_usage_errors(argv, msg, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1 and err.startswith("dapcf.experiments: ")


def test_perception_defaults_to_ideal():
    a = cli.parse_args(["ablation"])
    assert a.perception == "ideal" and a.compare_perception is None and cli.comparison_axis(a) is None
    a = cli.parse_args(["ablation", "--perception", "realistic", "--compare-perception", "ideal"])
    assert cli.comparison_axis(a) == ("perception", "realistic", "ideal")
    a = cli.parse_args(["ablation", "--realisation", "exact", "--compare-realisation", "typical"])
    assert cli.comparison_axis(a) == ("realisation", "exact", "typical")


class _Captured(Exception):
    pass


def _capture_flight_config(monkeypatch, spec):
    """The FlightConfig a task builds (its flight is not flown)."""
    import dapcf.fly

    seen = []

    def fake_run_flight(cfg, *args, **kwargs):
        seen.append(cfg)
        raise _Captured

    monkeypatch.setattr(dapcf.fly, "run_flight", fake_run_flight)
    with pytest.raises(_Captured):
        run_task(spec)
    return seen[0]


@pytest.mark.parametrize("perception", ["ideal", "realistic"])
def test_perception_reaches_every_flight(monkeypatch, perception):
    calls = []

    class Fake:
        def run(self, specs, desc=""):
            calls.extend(specs)
            return _fake_results(specs)

    cli.run_batch(["hover", "tunnels", "ablation"], 1, 0, Fake(), realisation="exact", perception=perception)
    assert calls and {s["perception"] for s in calls} == {perception}
    assert {s["realisation"] for s in calls} == {"exact"}
    assert any(s["kind"] == "se3" for s in calls)   # the second stage carries it too
    tunnel = next(s for s in calls if s["kind"] == "tunnel")
    cfg = _capture_flight_config(monkeypatch, tunnel)
    assert cfg.perception == perception and cfg.realisation == "exact"
    fp = cfg.flight_params()
    assert (fp.sim.odometry_source.name == "lio") == (perception == "realistic")
    # Tracking flights drop the LiDAR only when the odometry does not read it.
    hover = next(s for s in calls if s["kind"] == "tracking")
    cfg = _capture_flight_config(monkeypatch, hover)
    assert cfg.perception == perception
    assert cfg.params.get("sim", {}).get("lidar_enabled", True) == (perception == "realistic")


def test_realistic_hover_flies_on_the_lio(short_hovers):
    # The one real flight of the perception tests: realistic keeps the LiDAR on for a trajectory
    # mission (the LIO needs it) and its odometry error is the LIO's, larger than truth-plus-noise.
    m = run_task(dict(hover_spec("mdnmpc-indi"), perception="realistic"))["metrics"]
    ideal = short_hovers["mdnmpc-indi"]["metrics"]
    assert m["completed"] and not m["collided"]
    assert m["odometry_error_rms_m"] > ideal["odometry_error_rms_m"] > 0.0
    assert ideal["degenerate_time_fraction"] == 0.0 and 0.0 <= m["degenerate_time_fraction"] <= 1.0


class _TwoPerceptions(_TwoPlants):
    """Realistic perception: larger odometry error, the estimator degenerate half the flight, and
    fixed 2.0 m/s fails every flight with it."""

    def run(self, specs, desc=""):
        out = _fake_results(specs)
        for r in out:
            s = r["spec"]
            realistic = s.get("perception") == "realistic"
            m = r["metrics"]
            m.update({"lateral_error_max_m": 0.02, "vertical_error_max_m": 0.01, "time_to_exit_s": 6.0,
                      "odometry_error_rms_m": (0.03 if realistic else 0.002) + 0.001 * (s["seed"] % 2),
                      "degenerate_time_fraction": 0.5 if realistic else 0.0})
            if realistic and s.get("v_fixed_m_s") == 2.0:
                m.update({"success": False, "collided": True, "reason": "collision at (1, 0, 0)"})
        return out


def test_a_second_perception_is_reported_beside_the_first(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "Runner", _TwoPerceptions)
    rc = cli.main(["ablation", "--trials", "2", "--realisation", "exact", "--compare-perception", "realistic",
                   "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["perception"] == "ideal"
    cmp = js["comparison"]
    assert (cmp["axis"], cmp["primary"], cmp["perception"]) == ("perception", "ideal", "realistic")
    assert js["straight"]["fixed-2.0"]["odometry_error_rms_m"] == pytest.approx(0.0025)
    assert cmp["ablation"]["straight"]["fixed-2.0"]["odometry_error_rms_m"] == pytest.approx(0.0305)
    assert cmp["ablation"]["straight"]["fixed-2.0"]["success_rate"] == 0.0
    assert cmp["ablation"]["straight"]["fixed-1.5"]["success_rate"] == pytest.approx(0.5)
    assert cmp["ablation"]["curved"]["adaptive"]["degenerate_time_fraction"] == pytest.approx(0.5)
    rows = list(csv.DictReader(open(tmp_path / "ablation-realistic.csv")))
    assert {r["perception"] for r in rows} == {"realistic"} and {r["realisation"] for r in rows} == {"exact"}
    assert {r["perception"] for r in csv.DictReader(open(tmp_path / "ablation.csv"))} == {"ideal"}
    md = (tmp_path / "results.md").read_text()
    assert "Perception `ideal` (`--perception`), plants drawn from the `exact` profile" in md
    assert "## The perception: `ideal` beside `realistic`" in md and "## The plant" not in md
    assert ("| tunnel | policy | success (ideal) | success (realistic) | duration [s] (ideal) | duration [s] (realistic) "
            "| max lateral error [m] (ideal) | max lateral error [m] (realistic) | min clearance [m] (ideal) "
            "| min clearance [m] (realistic) | odometry error RMS [m] (ideal) | odometry error RMS [m] (realistic) "
            "| degenerate time (ideal) | degenerate time (realistic) | failure reasons (ideal) "
            "| failure reasons (realistic) |") in md
    assert ("| straight | fixed-2.0 | 1/2 [9–91 %] | 0/2 [0–66 %] | 7.00 [7.00, 7.00] | — | 0.020 | — | 0.050 | 0.050 "
            "| 0.0025 [0.0020, 0.0030] | 0.0305 [0.0300, 0.0310] | 0.000 [0.000, 0.000] | 0.500 [0.500, 0.500] "
            "| x | collision |") in md
    line = next(l for l in md.splitlines() if l.startswith("- Perception, ablation straight"))
    assert "fixed-1.5 1/2 [9–91 %] → 1/2 [9–91 %]; fixed-2.0 1/2 [9–91 %] → 0/2 [0–66 %]" in line
    # The main ablation table and its description list the 2.0 m/s limit too.
    assert "fixed 0.3 / 0.6 / 1.0 / 1.5 / 2.0 m/s" in md and "| curved | fixed-2.0 | mdnmpc-indi |" in md


def test_tunnels_perception_table_has_the_odometry_columns(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "Runner", _TwoPerceptions)
    rc = cli.main(["tunnels", "--trials", "2", "--perception", "realistic", "--compare-perception", "ideal",
                   "--out", str(tmp_path), "--json", "--no-progress"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["perception"] == "realistic" and js["comparison"]["perception"] == "ideal"
    assert js["sloped"]["degenerate_time_fraction"] == pytest.approx(0.5)
    assert js["comparison"]["tunnels"]["sloped"]["degenerate_time_fraction"] == 0.0
    md = (tmp_path / "results.md").read_text()
    assert "## The perception: `realistic` beside `ideal`" in md
    assert "| odometry error RMS [m] (realistic) | odometry error RMS [m] (ideal) | degenerate time (realistic) |" in md
    assert "| sloped | 1/2 [9–91 %] | 1/2 [9–91 %] |" in md
    line = next(l for l in md.splitlines() if l.startswith("- Perception, full DAPCF"))
    assert "sloped: 1/2 [9–91 %] (odometry error RMS 0.0305 [0.0300, 0.0310] m, degenerate 0.500 [0.500, 0.500]) with `realistic`" in line
    assert "with `ideal`" in line and "odometry error RMS 0.0025 [0.0020, 0.0030] m, degenerate 0.000" in line


def test_fixed_two_metres_per_second_is_an_ablation_policy():
    specs = batches.ablation_specs(1, 0)
    fast = [s for s in specs if s.get("v_fixed_m_s") == 2.0]
    assert len(fast) == len(batches.TUNNELS) and all(s["speed_policy"] == "fixed" for s in fast)
    assert batches.policy_of(fast[0]) == "fixed-2.0"
    assert [p for p in batches.POLICIES if p.startswith("fixed-")] == [
        "fixed-0.3", "fixed-0.6", "fixed-1.0", "fixed-1.5", "fixed-2.0"]


def test_paper_weights_row_flies_table_two_and_the_default_flies_the_tuned_cross_track_weight():
    from dapcf.fly import FlightConfig, controller_gains

    specs = [s for s in batches.ablation_specs(1, 0) if batches.policy_of(s) == "paper-weights"]
    assert len(specs) == len(batches.TUNNELS)
    assert all(s["controller"] == "mdnmpc-indi" and s["speed_policy"] == "adaptive" for s in specs)
    assert batches.controller_of_policy("paper-weights") == "mdnmpc-indi"
    paper = FlightConfig(tunnel="straight", params=specs[0]["params"]).flight_params()
    assert paper.mpc.mpc.q_cross_track == 0.0
    tuned = controller_gains("mdnmpc-indi")["mpc"]["mpc"]["q_cross_track"]
    assert tuned > 0.0
    # Every MDNMPC controller flies DAPCF's weights; only what it is named for differs.
    for c in ("mdnmpc-indi", "mdnmpc", "mdnmpc-integral"):
        assert FlightConfig(tunnel="straight", controller=c).flight_params().mpc.mpc.q_cross_track == tuned
    assert FlightConfig(tunnel="straight", controller="se3-tuned").flight_params().mpc.mpc.q_cross_track == 0.0
