"""Input limits (docs/inputs.md): every parameter has a plausible range in the one bounds table,
and every file and argument the flight stack reads is refused with a short one-line error naming
the file and the field when it is too big, too deep, special, binary, non-finite or absurd."""
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import dapcf
from dapcf import _core, config, limits, tunnels
from dapcf.fly import main as fly_main
from dapcf.vehicles import load_vehicle

from test_config import _described_structs

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = yaml.safe_load((config.CONFIG_DIR / "vehicles" / "dapcf-250.yaml").read_text())


def _bounded_kind(value) -> bool:
    """Fields bounded by the table (numbers, arrays, lists, strings), not by their type."""
    if config._is_params_struct(value) or isinstance(value, bool) or hasattr(type(value), "__members__"):
        return False
    return isinstance(value, (int, float, str, list, np.ndarray))


STRUCTS = _described_structs() + [_core.ButterworthParams, _core.ObserverProfileParams, _core.VoxelGridParams]


def test_the_bounds_cover_every_described_struct():
    described = {n for n in dir(_core) if hasattr(getattr(_core, n), "__dapcf_fields__")}
    assert described == {c.__name__ for c in STRUCTS}


@pytest.mark.parametrize("cls", STRUCTS, ids=lambda c: c.__name__)
def test_every_field_has_a_bound_with_a_reason_that_holds_its_default(cls):
    table = config.bounds()
    entries = table.get(cls.__name__, {})
    default = cls()
    ints = getattr(cls, "__dapcf_int_ranges__", {})
    for name, _ in cls.__dapcf_fields__:
        v = getattr(default, name)
        if not _bounded_kind(v):
            assert name not in entries, f"{cls.__name__}.{name} is bounded by its type"
            continue
        assert name in entries, f"{cls.__name__}.{name} has no entry in configs/parameter_bounds.yaml"
        b = entries[name]
        assert 10 <= len(b.why) <= 160, f"{cls.__name__}.{name}: a short reason"
        if isinstance(v, str):
            assert b.chars is not None and len(v) <= b.chars
            continue
        if isinstance(v, list):
            assert b.items is not None and len(v) <= b.items, name
            if name not in ints and (not v or config._is_params_struct(v[0])):  # a list of structs
                assert b.lo is None, name
                continue
        assert b.lo is not None and b.lo < b.hi, name
        if name in ints:  # the plausible range fits the C++ type, so no value in it can overflow
            assert ints[name][0] <= b.lo and b.hi <= ints[name][1], name
        values = np.atleast_1d(np.asarray(v, dtype=float))
        finite = values[np.isfinite(values)]  # NaN defaults mean "set by the program", inf "off"
        assert np.all((finite >= b.lo) & (finite <= b.hi)), f"{cls.__name__}.{name} default {v} outside the bound"
    assert set(entries) <= {n for n, _ in cls.__dapcf_fields__}, "a bound for a field that does not exist"


def test_every_integer_field_knows_its_cpp_range():
    assert _core.FlightParams.__dapcf_int_ranges__["seed"] == (0, 2 ** 64 - 1)
    assert _core.MpcParams.__dapcf_int_ranges__["horizon_steps"] == (-(2 ** 31), 2 ** 31 - 1)
    assert _core.MavlinkSimVehicleParams.__dapcf_int_ranges__["allow_unsigned_ids"][0] == 0


@pytest.mark.parametrize("path", sorted(p for p in config.CONFIG_DIR.rglob("*.yaml") if p.parent.name in
                                        ("tunnels", "scenes", "vehicles")), ids=lambda p: p.name)
def test_every_shipped_config_lies_inside_the_bounds(path):
    kind = path.parent.name
    if kind == "tunnels":
        tunnels.load_tunnel(path)
        tunnels.load_corridor(path)
    elif kind == "scenes":
        tunnels.load_scene(path)
    else:
        load_vehicle(path)


def test_shipped_controller_tunings_and_realisation_profiles_lie_inside_the_bounds():
    from dapcf import realisations

    for f in sorted((config.CONFIG_DIR / "controllers").glob("*.yaml")):
        config.build(_core.FlightParams, config.load_yaml(f).get("params"), path=f"{f.name}: params")
    for name in realisations.profile_names():
        realisations.load_profile(name)


def test_generated_tunnels_lie_inside_the_bounds(tmp_path):
    from dapcf import tunnel_generator as tg

    for i, family in enumerate(tg.FAMILIES):
        gen = tg.generate(family, i)
        tg.write(gen, tmp_path / f"{family}.yaml")
        tunnels.load_tunnel(tmp_path / f"{family}.yaml")


def _write(tmp_path, text, name="v.yaml"):
    f = tmp_path / name
    f.write_text(text) if isinstance(text, str) else f.write_bytes(text)
    return f


def _refused(load, arg, *patterns):
    with pytest.raises(dapcf.ConfigError) as e:
        load(arg)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) <= limits.MESSAGE_LIMIT, msg
    for p in patterns:
        assert p in msg, msg
    return msg


# ---- the absurd values --------------------------------------------------------------

def test_absurd_vehicle_values_are_refused_with_file_field_and_bound(tmp_path):
    for field, value in (("collision_radius_m", 1e308), ("mass_kg", 1e-300), ("arm_length_m", 1e-310),
                         ("motor_time_constant_s", 1e-9), ("rotor_drag_kg_s", [1e9, 1e9, 1e9])):
        f = _write(tmp_path, yaml.safe_dump(VEHICLE | {field: value}))
        _refused(load_vehicle, f, str(f), f"vehicle.{field}")
    f = _write(tmp_path, yaml.safe_dump(VEHICLE | {"collision_radius_m": 1e308}))
    assert "must be in [0.01, 3]" in _refused(load_vehicle, f)


def test_safety_margin_of_2_64_and_int_overflow_are_field_errors_not_type_errors():
    with pytest.raises(dapcf.ConfigError, match=r"params\.planner\.minco\.safety_margin_m: must be in \[0, 10\]"):
        config.build(_core.FlightParams, {"planner": {"minco": {"safety_margin_m": 2 ** 64}}}, path="params")
    for value in (2 ** 64, 2 ** 63, -(2 ** 63) - 1, 10 ** 400):
        with pytest.raises(dapcf.ConfigError, match=r"params\.mpc\.mpc\.horizon_steps: (must be in \[1, 200\]|\S+ does not fit the field's integer type)"):
            config.build(_core.FlightParams, {"mpc": {"mpc": {"horizon_steps": value}}}, path="params")
    with pytest.raises(dapcf.ConfigError, match=r"params\.seed: must be in"):
        config.build(_core.FlightParams, {"seed": 2 ** 63}, path="params")
    # the C++ type's range is checked even where a bound would allow more
    with pytest.raises(dapcf.ConfigError, match="does not fit the field's integer type"):
        config._check_number(2 ** 40, config.Bound(why="x", lo=0, hi=2 ** 50), (0, 2 ** 31 - 1), "f")


def test_non_finite_and_subnormal_floats_are_refused_and_inf_only_where_it_means_off():
    for value in (math.nan, math.inf, -math.inf, 5e-324, -1e-310):
        with pytest.raises(dapcf.ConfigError, match=r"^vehicle\.mass_kg: (must be|subnormal)"):
            config.build(_core.VehicleParams, {"mass_kg": value}, path="vehicle")
    p = config.build(_core.AStarParams, {"max_detour_m": math.inf})
    assert p.max_detour_m == math.inf
    with pytest.raises(dapcf.ConfigError, match="max_detour_m: must be finite"):
        config.build(_core.AStarParams, {"max_detour_m": -math.inf})
    assert config.build(_core.WindParams, {"constant_m_s": [0.0, -0.0, 1.0]}).constant_m_s[2] == 1.0


def test_an_empty_or_pieceless_tunnel_file_is_not_the_default_tunnel(tmp_path):
    for text in ("", "# only a comment\n"):
        _refused(tunnels.load_tunnel, _write(tmp_path, text, "t.yaml"), "t.yaml", "empty file")
    _refused(tunnels.load_tunnel, _write(tmp_path, "{}\n", "t.yaml"), "t.yaml", "tunnel.pieces: required")
    _refused(tunnels.load_tunnel, _write(tmp_path, "width_m: 0.8\n", "t.yaml"), "tunnel.pieces: required")
    _refused(tunnels.load_corridor, _write(tmp_path, "width_m: 0.8\n", "t.yaml"), "tunnel.pieces: required")
    _refused(load_vehicle, _write(tmp_path, ""), "empty file")


def test_list_lengths_and_tunnel_length_are_capped_before_building(tmp_path):
    t0 = time.perf_counter()
    pieces = "pieces:\n" + "  - {kind: straight, length_m: 0.5}\n" * 5000
    _refused(tunnels.load_tunnel, _write(tmp_path, pieces, "t.yaml"), "t.yaml", "tunnel.pieces: 5000 items (limit 200")
    pieces = "pieces: [" + "{kind: straight, length_m: 0.5}," * 21000 + "]\n"
    _refused(tunnels.load_tunnel, _write(tmp_path, pieces, "t.yaml"), "t.yaml", f"more than {limits.MAX_NODES} YAML nodes")
    assert time.perf_counter() - t0 < 5.0  # refused before 20 000 pieces are built and validated
    long = "pieces:\n" + "  - {kind: straight, length_m: 1000}\n" * 40
    _refused(tunnels.load_tunnel, _write(tmp_path, long, "t.yaml"), "centre line of 4e+04 m")
    _refused(tunnels.load_tunnel, _write(tmp_path, "pieces: [{kind: straight, length_m: 1.0e+12}]\n", "t.yaml"),
             "tunnel.pieces[0].length_m: must be in [0.01, 1000]")


# ---- files: size, depth, aliases, encoding, special files -------------------------------------

def test_special_files_are_refused_without_reading_them(tmp_path):
    d = tmp_path / "dir.yaml"
    d.mkdir()
    _refused(load_vehicle, d, "dir.yaml", "is a directory")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    _refused(load_vehicle, fifo, "fifo.yaml", "is a FIFO")  # neither blocks nor reads
    _refused(load_vehicle, "/dev/zero", "/dev/zero", "is a device")
    link = tmp_path / "zero.yaml"
    link.symlink_to("/dev/zero")
    _refused(load_vehicle, link, "zero.yaml", "is a device")
    assert time.perf_counter() - t0 < 2.0
    _refused(load_vehicle, tmp_path / "missing.yaml", "missing.yaml", "cannot read file")


def test_oversized_binary_and_non_utf8_files_name_the_file(tmp_path):
    _refused(load_vehicle, _write(tmp_path, "# " + "x" * limits.MAX_FILE_BYTES + "\nmass_kg: 1.0\n"),
             "v.yaml", f"(limit {limits.MAX_FILE_BYTES})")
    _refused(load_vehicle, _write(tmp_path, bytes(range(256))), "v.yaml", "binary file (NUL byte at offset 0)")
    _refused(load_vehicle, _write(tmp_path, "name: caf\xe9\n".encode("latin-1")), "v.yaml", "not UTF-8 text (byte 0xe9")
    _refused(load_vehicle, _write(tmp_path, "mass_kg: 1.0\n".encode("utf-16")), "v.yaml", "binary file")
    _refused(load_vehicle, _write(tmp_path, b"mass_kg: 1.0\n\xff\xfe"), "v.yaml", "not UTF-8 text (byte 0xff at offset 13)")


def test_billion_laughs_is_refused_quickly_without_expanding(tmp_path):
    lines = ['a0: &a0 "lol"'] + [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    f = _write(tmp_path, "\n".join(lines) + "\nmass_kg: *a9\n")
    t0 = time.perf_counter()
    _refused(load_vehicle, f, "v.yaml", "YAML nodes once aliases are expanded")
    assert time.perf_counter() - t0 < 1.0
    _refused(load_vehicle, _write(tmp_path, "a: &r [1, *r]\n"), "v.yaml", "inside its own anchor")
    # an alias that expands to little is fine (and still checked as a value)
    ok = _write(tmp_path, "x: &m 1.2\nmass_kg: *m\n")
    _refused(load_vehicle, ok, "vehicle.x: unknown field")
    f = _write(tmp_path, yaml.safe_dump(VEHICLE) + "rotor_drag_kg_s: &d [0.4, 0.4, 0.6]\n")
    assert load_vehicle(f).rotor_drag_kg_s[2] == 0.6


def test_deep_nesting_and_long_scalars_are_refused_before_composing(tmp_path):
    for n in (33, 1000, 100000):  # libyaml's scanner looks ahead and may stop first, at its own depth limit
        msg = _refused(load_vehicle, _write(tmp_path, "mass_kg: " + "[" * n + "1" + "]" * n + "\n"), "v.yaml")
        assert f"nested more than {limits.MAX_DEPTH} levels" in msg or "exceeded maximum nesting depth" in msg, msg
    deep_alias = "a: &a " + "[" * 20 + "1" + "]" * 20 + "\nb: " + "[" * 20 + "*a" + "]" * 20 + "\n"
    _refused(load_vehicle, _write(tmp_path, deep_alias), "once aliases are expanded")
    _refused(load_vehicle, _write(tmp_path, "mass_kg: " + "9" * 5000 + "\n"), "a value of 5000 characters")
    _refused(load_vehicle, _write(tmp_path, "mass_kg: !!python/object/apply:os.system ['true']\n"), "not valid YAML")


def test_messages_never_echo_a_long_value(tmp_path):
    big = "y" * 4000
    for text in (f"mass_kg: {big}\n", f"{big}: 1\n", f"motor_model: {big}\n", f"inertia_kg_m2: [{'1, ' * 3000}1]\n"):
        msg = _refused(load_vehicle, _write(tmp_path, text), "v.yaml")
        assert len(msg) < 400 and big[:100] not in msg
    assert limits.shown("\x1b[31m\n" + "z" * 100) .count("\n") == 0
    assert len(limits.one_line("e" * 10 ** 7)) <= limits.MESSAGE_LIMIT


# ---- the command line --------------------------------------------------------------------------

def _fly(argv, capsys):
    try:
        rc = fly_main(argv)
    except SystemExit as e:  # argparse's own errors
        rc = e.code
    return rc, capsys.readouterr().err.strip()


def test_fly_arguments_are_one_line_errors_with_status_2(tmp_path, capsys):
    for argv, expect in ((["--seed", "x"], "--seed"), (["--seed", str(2 ** 64)], "--seed: must be in"),
                         (["--seed", "-1"], "--seed: must be in"), (["--v-fixed", "nan"], "--v-fixed: must be a number"),
                         (["--v-fixed", "1e-320"], "--v-fixed: subnormal"), (["--v-fixed", "inf"], "--v-fixed: must be finite"),
                         (["--v-fixed", "99"], "--v-fixed: must be in [0.05, 10]"),
                         (["--tunnel", "x" * 100000], "--tunnel"), (["--vehicle", "no-such"], "vehicle: unknown preset"),
                         (["--tunnel-file", str(tmp_path)], "is a directory"), (["--mission", "/dev/zero"], "is a device"),
                         (["--bogus"], "unrecognized arguments")):
        # --print-config stops before any flight; the tunnel file is read only when the world is built
        rc, err = _fly(argv + ([] if argv[0] == "--tunnel-file" else ["--print-config"]), capsys)
        assert rc == 2, (argv, err)
        assert err.count("\n") == 0 and len(err) <= limits.MESSAGE_LIMIT and "Traceback" not in err, err
        assert expect in err, err


def test_a_mission_file_error_names_the_file_and_the_field(tmp_path, capsys):
    m = _write(tmp_path, "tunnel: straight\nparams: {planner: {minco: {safety_margin_m: 18446744073709551616}}}\n",
               "m.yaml")
    assert fly_main(["--mission", str(m), "--print-config"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"dapcf.fly: {m}: params.planner.minco.safety_margin_m: must be in [0, 10]"), err
    m.write_text("tunnel: straight\nseed: 18446744073709551616\n")
    assert fly_main(["--mission", str(m), "--print-config"]) == 2
    assert f"{m}: seed: must be in" in capsys.readouterr().err
    m.write_text("tunnel: straight\ncontroller: pid\n")
    assert fly_main(["--mission", str(m), "--print-config"]) == 2
    assert f"{m}: controller: must be one of" in capsys.readouterr().err
    m.write_text("tunnel: spiral\n")
    assert fly_main(["--mission", str(m), "--print-config"]) == 2
    assert f"{m}: tunnel: unknown preset 'spiral'" in capsys.readouterr().err


def test_fly_subprocess_on_special_and_binary_files_exits_2_with_one_line(tmp_path):
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    binary = _write(tmp_path, bytes(range(1, 256)) * 4, "b.yaml")
    for argv in (["--mission", "/dev/zero"], ["--mission", str(fifo)], ["--vehicle", str(binary)]):
        out = subprocess.run([sys.executable, "-m", "dapcf.fly", *argv, "--json", "--log", str(tmp_path / "f.mcap")],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, out.stderr
        err = out.stderr.strip()
        assert err.count("\n") == 0 and "Traceback" not in err and argv[1] in err, err
