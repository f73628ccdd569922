"""Config loading: unknown keys, wrong types and bad values are ConfigErrors naming the field;
random and malformed YAML never crashes a loader."""
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, strategies as st

import dapcf
from dapcf import _core, config
from dapcf.vehicles import load_vehicle


def test_preset_loads_the_paper_vehicle():
    v = load_vehicle("dapcf-250")
    assert v.mass_kg == 1.05
    assert np.allclose(v.rotor_drag_kg_s, [0.48, 0.50, 0.65])


def test_unknown_key_is_named(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("mass_kg: 1.0\nmas_kg: 2.0\n")
    with pytest.raises(dapcf.ConfigError, match=r"vehicle\.mas_kg: unknown field"):
        load_vehicle(f)


def test_bad_value_names_field_and_bound(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("motor_time_constant_s: -0.1\n")
    with pytest.raises(dapcf.ConfigError, match=r"vehicle\.motor_time_constant_s: must be > 0"):
        load_vehicle(f)


def test_wrong_type_and_length_are_named(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("mass_kg: heavy\n")
    with pytest.raises(dapcf.ConfigError, match=r"vehicle\.mass_kg"):
        load_vehicle(f)
    f.write_text("inertia_kg_m2: [1, 2]\n")
    with pytest.raises(dapcf.ConfigError, match=r"vehicle\.inertia_kg_m2"):
        load_vehicle(f)
    f.write_text("motor_model: jet\n")
    with pytest.raises(dapcf.ConfigError, match=r"vehicle\.motor_model"):
        load_vehicle(f)


def test_enum_by_name_and_nested_structs():
    v = config.build(_core.VehicleParams, {"motor_model": "speed_lag"})
    assert v.motor_model == _core.MotorModel.speed_lag
    p = config.build(_core.SimulatorParams, {"sensors": {"imu": {"rate_hz": 500.0}}}, path="simulator")
    assert p.sensors.imu.rate_hz == 500.0
    with pytest.raises(dapcf.ConfigError, match=r"simulator\.sensors\.imu\.rate_hz"):
        config.build(_core.SimulatorParams, {"sensors": {"imu": {"rate_hz": -1}}}, path="simulator")
    with pytest.raises(dapcf.ConfigError, match=r"simulator\.sensors\.imu\.ratehz: unknown field"):
        config.build(_core.SimulatorParams, {"sensors": {"imu": {"ratehz": 1}}}, path="simulator")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(dapcf.ConfigError, match="cannot read"):
        load_vehicle(tmp_path / "nope.yaml")
    f = tmp_path / "bad.yaml"
    f.write_text("mass_kg: [1,\n")
    with pytest.raises(dapcf.ConfigError, match="not valid YAML"):
        load_vehicle(f)
    f.write_text("- 1\n- 2\n")
    with pytest.raises(dapcf.ConfigError, match="top level must be a mapping"):
        load_vehicle(f)
    with pytest.raises(dapcf.ConfigError, match="unknown preset"):
        load_vehicle("no-such-vehicle")


FIELDS = config._fields(_core.VehicleParams)
values = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(allow_nan=True), max_size=5),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@given(st.dictionaries(st.sampled_from(FIELDS + ("bogus", "")), values, max_size=6))
def test_random_field_values_only_raise_config_error(data):
    try:
        v = config.build(_core.VehicleParams, data, path="vehicle")
    except dapcf.ConfigError as e:
        assert str(e).startswith("vehicle")
    else:
        assert math.isfinite(v.mass_kg)
        v.validate()


@given(st.text(max_size=80))
def test_random_yaml_text_only_raises_config_error(tmp_path_factory, text):
    f = tmp_path_factory.mktemp("y") / "v.yaml"
    f.write_text(text)
    try:
        load_vehicle(f)
    except dapcf.ConfigError:
        pass


@given(st.recursive(st.one_of(st.none(), st.integers(), st.floats(), st.text(max_size=5)),
                    lambda c: st.one_of(st.lists(c, max_size=3), st.dictionaries(st.text(max_size=5), c, max_size=3)),
                    max_leaves=10))
def test_random_yaml_documents_only_raise_config_error(tmp_path_factory, doc):
    f = tmp_path_factory.mktemp("y") / "v.yaml"
    f.write_text(yaml.safe_dump(doc))
    try:
        load_vehicle(f)
    except dapcf.ConfigError:
        pass
