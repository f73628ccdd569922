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
    f.write_text("motor_time_constant_s: -0.1\n")  # the bounds table (configs/parameter_bounds.yaml)
    with pytest.raises(dapcf.ConfigError, match=r"v\.yaml: vehicle\.motor_time_constant_s: must be in \[0\.001, 1\]"):
        load_vehicle(f)
    f.write_text("rotor_thrust_min_N: 9.0\n")  # a relation between fields: the struct's validate()
    with pytest.raises(dapcf.ConfigError, match=r"v\.yaml: vehicle\.rotor_thrust_max_N: must be > rotor_thrust_min_N"):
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


def test_realistic_perception_is_selectable_from_yaml():
    p = config.build(_core.SimulatedVehicleParams,
                     yaml.safe_load("lidar: {model: mid360, mid360: {decimation: 4}}\nodometry_source: lio\n"), path="sim")
    assert p.lidar.model == _core.LidarModel.mid360
    assert p.lidar.mid360.decimation == 4 and p.lidar.mid360.points_per_s == 200000.0
    assert p.odometry_source == _core.OdometrySource.lio
    with pytest.raises(dapcf.ConfigError, match=r"odometry_source"):
        config.build(_core.SimulatedVehicleParams, {"odometry_source": "lio", "lidar_enabled": False}, path="sim")
    with pytest.raises(dapcf.ConfigError, match=r"sim\.lidar\.model"):
        config.build(_core.SimulatedVehicleParams, {"lidar": {"model": "velodyne"}}, path="sim")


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


# ---- one description per params struct ------------------------------------------------------

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
DESCRIBED_ROOTS = (_core.FlightParams, _core.TunnelSpec, _core.RoomSpec, _core.CompanionLinkParams,
                   _core.MavlinkSimVehicleParams, _core.ExternalVehicleParams)


def _described_structs():
    seen, todo = [], list(DESCRIBED_ROOTS) + [_core.BoxSpec, _core.FanSpec, _core.OpeningSpec, _core.WallSpec,
                                              _core.ProfilePoint, _core.TunnelPiece, _core.CorridorSpec]
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.append(cls)
        d = cls()
        for name, _ in cls.__dapcf_fields__:
            v = getattr(d, name)
            if config._is_params_struct(v):
                todo.append(type(v))
            elif isinstance(v, list) and v and config._is_params_struct(v[0]):
                todo.append(type(v[0]))
    return seen


def _declared_members(struct: str) -> list[str]:
    """Data members of `struct Name {` as its C++ header declares them (read independently of the
    description: a member the description forgot shows up here)."""
    import re
    for h in list((ROOT / "cpp" / "include").rglob("*.hpp")) + list((ROOT / "bench").glob("*.hpp")):
        text = h.read_text()
        m = re.search(rf"^struct {struct} \{{\n", text, re.M)
        if not m:
            continue
        body = text[m.end():text.index("\n};", m.end())]
        names, depth = [], 0
        for line in body.split("\n"):
            top = depth == 0
            depth += line.count("{") - line.count("}")
            code = line.split("//")[0].rstrip()
            if not top or not code.startswith("  ") or code.startswith("   "):
                continue
            if re.match(r"\s*(template|static|void|bool operator|//)", code) or "(" in code.split("=")[0]:
                continue
            mm = re.match(r"^  [\w:<>, ]+?[\w>]\s+(\w+)\s*(=|\{|;)", code)
            if mm:
                names.append(mm.group(1))
        return names
    raise AssertionError(f"no header declares struct {struct}")


@pytest.mark.parametrize("cls", _described_structs(), ids=lambda c: c.__name__)
def test_the_description_lists_every_declared_member(cls):
    described = [n for n, _ in cls.__dapcf_fields__]
    assert described == _declared_members(cls.__name__)
    assert all(doc for _, doc in cls.__dapcf_fields__), "every field says what it is"


@pytest.mark.parametrize("cls", _described_structs(), ids=lambda c: c.__name__)
def test_every_described_field_is_reachable_from_yaml(cls):
    default = cls()
    for name, _ in cls.__dapcf_fields__:
        v = getattr(default, name)
        value = config.to_dict(v) if config._is_params_struct(v) else config.to_dict(default)[name]
        if isinstance(v, list) and v and config._is_params_struct(v[0]):
            value = [config.to_dict(i) for i in v]
        try:
            built = config.build(cls, yaml.safe_load(yaml.safe_dump({name: value})), path="x")
        except dapcf.ConfigError as e:  # a struct whose defaults need a value (e.g. a hold point)
            assert "unknown field" not in str(e), str(e)
            continue
        assert config.to_dict(built)[name] == config.to_dict(default)[name], name


def test_parameter_reference_is_current():
    assert (ROOT / "docs" / "parameters.md").read_text() == config.parameter_reference(), \
        "regenerate: python -m dapcf.config docs --out docs/parameters.md"
