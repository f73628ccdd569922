"""Vehicle realisations: the profiles load and validate, the simulated plant differs from the
nominal model while the flight stack keeps the nominal vehicle, and the drawn plant is in the
summary and the log so a flight can be replayed."""
import json

import numpy as np
import pytest

from dapcf import _core, config
from dapcf._core import ConfigError, RealisationProfile, Simulator, SimulatorParams, VehicleState
from dapcf.fly import FlightConfig, run_flight
from dapcf.realisations import DEFAULT_REALISATION, PROFILES_FILE, drawn, load_profile, profile_names
from dapcf.vehicles import load_vehicle


def test_profiles_exist_and_validate():
    assert {"exact", "typical", "worn"} <= set(profile_names())
    assert DEFAULT_REALISATION == "typical"
    for name in profile_names():
        load_profile(name)
    exact = config.to_dict(load_profile("exact"))
    assert exact == config.to_dict(RealisationProfile())  # all zero: the nominal plant


def test_unknown_or_bad_profile_is_a_one_line_config_error(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="realisation: unknown profile 'nope'"):
        FlightConfig(realisation="nope").flight_params()
    bad = tmp_path / "r.yaml"
    bad.write_text("p:\n  mass_rel_std: -0.1\n")
    monkeypatch.setattr("dapcf.realisations.PROFILES_FILE", bad)
    with pytest.raises(ConfigError, match="realisation.p.mass_rel_std"):
        load_profile("p")


def test_flight_stack_keeps_the_nominal_vehicle():
    nominal = config.to_dict(load_vehicle())
    for name in ("exact", "typical"):
        p = FlightConfig(realisation=name).flight_params()
        assert config.to_dict(p.vehicle) == nominal
        assert config.to_dict(p.sim.simulator.realisation) == config.to_dict(load_profile(name))
    # A mission's params override single fields of the profile.
    p = FlightConfig(realisation="typical", params={"sim": {"simulator": {"realisation": {"mass_rel_std": 0.0}}}})
    assert p.flight_params().sim.simulator.realisation.mass_rel_std == 0.0
    assert p.flight_params().sim.simulator.realisation.inertia_rel_std == load_profile("typical").inertia_rel_std


def test_drawn_plant_is_deterministic_and_is_what_the_simulator_flies():
    v = load_vehicle()
    prof = load_profile("typical")
    a, b, c = drawn(v, prof, 11), drawn(v, prof, 11), drawn(v, prof, 12)
    assert a == b and a != c
    assert a["mass_kg"] != v.mass_kg and len(a["thrust_coeff_N_per_rpm2"]) == 4
    e = drawn(v, load_profile("exact"), 11)
    assert e["mass_kg"] == v.mass_kg and e["motor_gain"] == [1.0] * 4 and not e["battery"]["enabled"]
    sp = SimulatorParams()
    sp.realisation = prof
    sim = Simulator(v, sp)
    sim.reset(VehicleState.hover(np.zeros(3), v.hover_thrust_per_rotor_N()), 11)
    assert sim.realisation == a


def _open_loop(profile: str, seed: int = 3):
    v = load_vehicle()
    sp = SimulatorParams()
    sp.sensors_enabled = False
    sp.realisation = load_profile(profile)
    sim = Simulator(v, sp)
    sim.reset(VehicleState.hover(np.array([0.0, 0.0, 1.0]), v.hover_thrust_per_rotor_N()), seed)
    cmds = np.full((50, 4), v.hover_thrust_per_rotor_N())
    return sim, sim.run_open_loop(cmds, 10)["x"]


def test_plant_differs_from_the_model_and_exact_hovers_still():
    _, exact = _open_loop("exact")
    assert np.abs(exact[:, :3] - [0.0, 0.0, 1.0]).max() < 1e-9  # the nominal hover command holds
    sim, typical = _open_loop("typical")
    assert np.abs(typical[-1, :3] - exact[-1, :3]).max() > 1e-3
    assert sim.battery_soc < sim.realisation["battery"]["initial_soc"]  # the pack discharges


def test_flights_with_exact_and_typical_differ_and_record_the_plant(tmp_path):
    from dapcf.report import read_flight

    short = {"mission": {"max_duration_s": 4.0}}
    a = run_flight(FlightConfig(tunnel="straight", seed=7, realisation="exact", params=short,
                                log=str(tmp_path / "a.mcap")))
    b = run_flight(FlightConfig(tunnel="straight", seed=7, realisation="typical", params=short,
                                log=str(tmp_path / "b.mcap")))
    assert not np.array_equal(a.telemetry["p_true"], b.telemetry["p_true"], equal_nan=True)
    assert a.summary["realisation"]["profile"] == "exact"
    rb = b.summary["realisation"]
    assert rb["profile"] == "typical" and rb["seed"] == 7
    assert rb["drawn"] == drawn(load_vehicle(), load_profile("typical"), 7)
    meta = read_flight(tmp_path / "b.mcap").metadata["dapcf.provenance"]
    assert json.loads(meta["realisation"]) == json.loads(json.dumps(rb))


def _tunnel_lateral(res):
    """Mean lateral error e_y and mean phantom force f̂_y − f_y inside the straight tunnel."""
    t = res.telemetry
    s = t["tunnel_s_m"]
    m = np.isfinite(t["p_true"][:, 0]) & np.isfinite(t["p_ref"][:, 0]) & (s >= 0.0) & (s <= 3.6)
    e_y = (t["p_true"] - t["p_ref"])[m, 1]
    phantom = np.nanmean(t["f_hat_W"][m, 1]) - np.nanmean(t["f_true_W"][m, 1])
    return float(np.mean(e_y)), float(phantom)


def test_level_trim_takes_the_accelerometer_misalignment_out_of_the_force_estimate():
    """With the typical plant (seed 0) the accelerometer's cross-axis error reads as a lateral
    force the vehicle does not feel; the MDNMPC compensates it and flies off-centre. The take-off's
    level trim (mission.level_trim_s) removes most of it, and the flight keeps closer to the centre.
    (The smallest clearance no longer moves with it: the MDNMPC's cross-track weight holds the
    offset to 1.9 cm without the trim, and the turbulence sets the worst moment; 0.036 m either way.)"""
    off = run_flight(FlightConfig(tunnel="straight", seed=0), write_log=False)
    on = run_flight(FlightConfig(tunnel="straight", seed=0, params={"mission": {"level_trim_s": 1.0}}),
                    write_log=False)
    assert off.summary["success"] and on.summary["success"]
    e_off, phantom_off = _tunnel_lateral(off)
    e_on, phantom_on = _tunnel_lateral(on)
    assert abs(phantom_off) > 0.15                 # 0.31 N measured
    assert abs(phantom_on) < 0.5 * abs(phantom_off)
    assert abs(e_on) < 0.6 * abs(e_off)            # 1.9 cm off-centre without the trim, 0.8 cm with it
    assert any("level trim" in text for _, _, text in on.events)
    # It hovers the trim at the start: the take-off ends about level_trim_s later.
    ph_off, ph_on = (np.asarray(r.telemetry["phase"]) for r in (off, on))
    t_off = off.telemetry["t_s"][np.argmax(ph_off != 0)]
    t_on = on.telemetry["t_s"][np.argmax(ph_on != 0)]
    assert t_on - t_off == pytest.approx(1.0, abs=0.15)


def test_level_trim_shorter_than_the_observer_window_is_refused():
    with pytest.raises(ConfigError, match="level_trim_s"):
        FlightConfig(tunnel="straight", params={"mission": {"level_trim_s": 0.5}}).flight_params()
