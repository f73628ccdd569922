"""Set-up checks against the simulated vehicle: its ArduPilot-style parameter server and
SETUP_SIGNING, `python -m dapcf.vehicle check` and `provision-key`, and their bad input."""
from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dapcf import link as L
from dapcf import vehicle as V
from dapcf import vehicle_setup as S
from dapcf.link import mavlink

ROOT = Path(__file__).resolve().parents[2]
TYPE_INT8, TYPE_INT16, TYPE_INT32, TYPE_REAL32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16,
                                                  mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32)


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


@pytest.fixture
def key_file(tmp_path):
    p = tmp_path / "mavlink.key"
    L.write_key(p)
    return p


class Running:
    """dapcf.vehicle in a thread of this process."""

    def __init__(self, key, **kw):
        self.port = free_port()
        self.url = f"udp:127.0.0.1:{self.port}"
        self.v = V.MavlinkVehicle(self.url, key, tunnel="straight", seed=1, **kw)
        self.out = {}
        self.th = threading.Thread(target=lambda: self.out.update(self.v.run(30.0)), daemon=True)
        self.th.start()

    def close(self):
        self.v.stop()
        self.th.join(5)


@pytest.fixture
def running():
    made = []

    def make(key, **kw):
        r = Running(key, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def sim_table() -> list[tuple[str, float]]:
    return S.read_parm(S.sim_params_file())


def write_parm(path, table) -> Path:
    path.write_text("".join(f"{n},{v:g}\n" for n, v in table))
    return path


def run_check(capsys, url, *extra) -> tuple[int, dict]:
    rc = V.main(["check", "--connect", url, "--json", *extra])
    out = capsys.readouterr().out
    return rc, json.loads(out)


# --- the parameter file and the requirements table (no vehicle) ----------------------------------

def test_parm_files_in_both_ardupilot_formats(tmp_path):
    f = tmp_path / "a.parm"
    f.write_text("# Mission Planner\nFRAME_CLASS,1\nMOT_SPIN_MIN 0.15  # MAVProxy\n\n SERIAL1_BAUD\t921\n")
    assert S.read_parm(f) == [("FRAME_CLASS", 1.0), ("MOT_SPIN_MIN", 0.15), ("SERIAL1_BAUD", 921.0)]
    for text, what in (("FRAME_CLASS,1\nFRAME_CLASS,2\n", "a.parm:2: FRAME_CLASS given twice"),
                       ("frame_class,1\n", "a.parm:1: 'frame_class' is not an ArduPilot parameter name"),
                       ("A_NAME_OF_17_CHRS,1\n", "is not an ArduPilot parameter name"),
                       ("X,abc\n", "a.parm:1: X: 'abc' is not a number"), ("X,nan\n", "must be finite"),
                       ("X,1,2\n", "expected NAME,VALUE")):
        f.write_text(text)
        with pytest.raises(ValueError, match=re.escape(what)):
            S.read_parm(f)


def test_the_simulated_vehicle_table_meets_every_requirement():
    reqs, _ = S.load_requirements()
    rows = S.evaluate(reqs, dict(sim_table()))
    assert [r["name"] for r in rows if r["status"] != "ok"] == []
    # Every parameter the guide's steps name is required, apart from the script's state.
    names = {r.name for r in reqs}
    for n in ("SCR_ENABLE", "SERVO1_FUNCTION", "FRAME_CLASS", "FRAME_TYPE", "SERIAL1_PROTOCOL", "SERIAL1_BAUD",
              "MOT_SPIN_MIN", "MOT_THST_EXPO", "SYSID_THISMAV", "FS_CRASH_CHECK", "SCHED_LOOP_RATE",
              "SCR_VM_I_COUNT", "DPC_BENCH", "DPC_SYSID", "RC{n}_OPTION"):
        assert n in names


def test_requirement_kinds_relations_and_families():
    reqs, _ = S.load_requirements()
    by = {r.name: r for r in reqs}
    table = dict(sim_table())

    def status(name, **changes):
        t = {**table, **changes}
        for k in [k for k, v in changes.items() if v is None]:
            del t[k]
        return next(r for r in S.evaluate(reqs, t) if r["name"] == name)

    assert status("MOT_PWM_TYPE", MOT_PWM_TYPE=6)["status"] == "ok"
    assert status("MOT_PWM_TYPE", MOT_PWM_TYPE=4)["status"] == "wrong"
    assert status("MOT_BAT_VOLT_MAX", MOT_BAT_VOLT_MAX=float(np.float32(16.8)))["status"] == "ok"
    assert status("MOT_BAT_VOLT_MAX", MOT_BAT_VOLT_MAX=16.7)["status"] == "wrong"
    # MOT_SPIN_MIN must clear MOT_SPIN_ARM by 0.03: in range on its own, wrong beside a high ARM.
    assert status("MOT_SPIN_MIN", MOT_SPIN_MIN=0.14, MOT_SPIN_ARM=0.1)["status"] == "ok"
    assert status("MOT_SPIN_MIN", MOT_SPIN_MIN=0.14, MOT_SPIN_ARM=0.1)["required"] == "0.05 to 0.3, ≥ MOT_SPIN_ARM + 0.03"
    assert status("MOT_SPIN_MIN", MOT_SPIN_MIN=0.14, MOT_SPIN_ARM=0.12)["status"] == "wrong"
    # float32 as PARAM_VALUE carries them: 0.13 beside 0.1 is exactly on the bound.
    f32 = lambda x: float(np.float32(x))  # noqa: E731
    assert status("MOT_SPIN_MIN", MOT_SPIN_MIN=f32(0.13), MOT_SPIN_ARM=f32(0.1))["status"] == "ok"
    assert status("MOT_SPIN_MIN", MOT_SPIN_ARM=None)["status"] == "wrong"  # no ARM: the relation cannot hold
    assert status("SCR_VM_I_COUNT", SCR_VM_I_COUNT=9999)["status"] == "wrong"
    assert status("SCR_VM_I_COUNT", SCR_VM_I_COUNT=20000)["status"] == "ok"
    # Any one RC channel as the E-stop switch.
    assert status("RC{n}_OPTION", RC7_OPTION=0, RC12_OPTION=31)["parameter"] == "RC12_OPTION"
    assert status("RC{n}_OPTION", RC7_OPTION=0)["status"] == "wrong"
    assert status("RC{n}_OPTION", RC7_OPTION=None)["status"] == "missing"
    assert by["FRAME_CLASS"].fix.startswith("set FRAME_CLASS to 1")
    assert by["MOT_SAFE_DISARM"].fix == "set MOT_SAFE_DISARM to 0"  # the generated default


def test_a_broken_requirements_table_names_the_entry(tmp_path):
    f = tmp_path / "r.yaml"
    for text, what in (("requirements: []\n", "non-empty list 'requirements'"),
                       ("requirements:\n  - {name: X, equals: 1, range: [0, 1]}\n", "X: needs exactly one of"),
                       ("requirements:\n  - {name: X, equals: one}\n", "X: equals: expected a number"),
                       ("requirements:\n  - {name: X, range: [2, 1]}\n", "X: range lo > hi"),
                       ("requirements:\n  - {name: X, equals: 1, colour: red}\n", "X: unknown key 'colour'"),
                       ("requirements:\n  - {name: 'RC{n}_OPTION', equals: 31}\n", "needs n: [first, last]")):
        f.write_text(text)
        with pytest.raises(ValueError, match=re.escape(what)):
            S.load_requirements(f)


def test_the_guide_agrees_with_the_requirements_table():
    doc = (ROOT / "docs" / "vehicle-setup.md").read_text()
    assert S.docs_block() in doc, "regenerate: python -m dapcf.vehicle_setup docs --out docs/vehicle-setup.md"
    reqs, not_checked = S.load_requirements()
    known = {n for r in reqs for n in r.names} | {r.name.replace("{n}", "x") for r in reqs}
    known |= {x["name"] for x in not_checked}
    # Every parameter in the first column of a table of the guide's steps is checked or listed
    # as not checked (with its reason).
    steps = doc.split(S.DOC_BEGIN)[0]
    named = set()
    for line in steps.splitlines():
        m = re.match(r"\| (.*?) \|", line)
        if m:
            named |= set(re.findall(r"`([A-Z][A-Z0-9_]*[A-Z0-9])`", m.group(1)))
            for a, b in re.findall(r"`SERVO(\d)_FUNCTION` … `SERVO(\d)_FUNCTION`", m.group(1)):
                named |= {f"SERVO{k}_FUNCTION" for k in range(int(a), int(b) + 1)}
    assert named, "no parameter tables found"
    assert sorted(named - known) == []


# --- the parameter server of the simulated vehicle, read with pymavlink ---------------------------

def _client(url, key=None):
    return S.FcClient(url, key)


def _values(fc, timeout_s=1.0):
    out = []
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        out += [m for m in fc.receive(0.05) if m.get_type() == "PARAM_VALUE"]
    return out


def test_parameter_list_as_ardupilot_sends_it(running, key_file, tmp_path):
    key = L.load_key(key_file)
    table = sim_table() + [("BATT_ARM_VOLTAGE", 14.2)]  # a name of exactly 16 characters
    r = running(key, params_file=write_parm(tmp_path / "p.parm", table))
    fc = _client(r.url, key)
    try:
        fc.send(fc.ep.mav.param_request_list_encode(1, 1))
        got = _values(fc)
    finally:
        fc.close()
    assert len(got) == len(table)
    assert sorted(m.param_index for m in got) == list(range(len(table)))
    assert {m.param_count for m in got} == {len(table)}
    assert all(m._signed for m in got)
    by = {S._param_id(m): m for m in got}
    assert [S._param_id(m) for m in sorted(got, key=lambda m: m.param_index)] == [n for n, _ in table]
    # MAV_PARAM_TYPE of each one's ArduPilot declaration.
    types = {n: by[n].param_type for n in by}
    assert types["SCR_ENABLE"] == types["FRAME_CLASS"] == types["FS_CRASH_CHECK"] == TYPE_INT8
    assert types["SERIAL1_PROTOCOL"] == types["BRD_SER1_RTSCTS"] == TYPE_INT8
    assert types["SERVO1_FUNCTION"] == types["MOT_PWM_MIN"] == types["SYSID_THISMAV"] == TYPE_INT16
    assert types["SCHED_LOOP_RATE"] == types["RC7_OPTION"] == TYPE_INT16
    assert types["SERIAL1_BAUD"] == types["SCR_VM_I_COUNT"] == types["SCR_HEAP_SIZE"] == TYPE_INT32
    assert types["MOT_SPIN_MIN"] == types["MOT_THST_EXPO"] == types["DPC_TIMEOUT_MS"] == TYPE_REAL32
    assert by["MOT_BAT_VOLT_MAX"].param_value == pytest.approx(16.8, rel=1e-6)
    # param_id is 16 bytes, NUL-padded, with no terminator at 16 characters.
    def param_id_bytes(m):  # MAVLink 2: 10 header bytes, then value (4), count (2), index (2), id (16)
        return bytes(m._msgbuf)[10 + 8:10 + 24]

    assert param_id_bytes(by["BATT_ARM_VOLTAGE"]) == b"BATT_ARM_VOLTAGE"
    assert param_id_bytes(by["FRAME_CLASS"]) == b"FRAME_CLASS".ljust(16, b"\0")
    # The running vehicle's own script settings and boot number.
    assert by["DPC_BOOT"].param_value == r.v.session
    assert by["DPC_TIMEOUT_MS"].param_value == 50.0


def test_parameter_read_by_name_and_by_index(running, key_file):
    key = L.load_key(key_file)
    r = running(key)
    table = sim_table()
    fc = _client(r.url, key)
    try:
        fc.send(fc.ep.mav.param_request_read_encode(1, 1, b"SERIAL1_BAUD", -1))
        (m,) = _values(fc, 0.5)
        assert (S._param_id(m), m.param_value, m.param_type, m.param_index, m.param_count) == (
            "SERIAL1_BAUD", 921.0, TYPE_INT32, 65535, len(table))
        fc.send(fc.ep.mav.param_request_read_encode(1, 1, b"", 3))
        (m,) = _values(fc, 0.5)
        assert (S._param_id(m), m.param_index) == (table[3][0], 3)
        # An index wins over the name, as in ArduPilot.
        fc.send(fc.ep.mav.param_request_read_encode(1, 1, b"SERIAL1_BAUD", 0))
        (m,) = _values(fc, 0.5)
        assert (S._param_id(m), m.param_index) == (table[0][0], 0)
        # Unknown names, indices past the end and other systems get no reply.
        fc.send(fc.ep.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1))
        fc.send(fc.ep.mav.param_request_read_encode(1, 1, b"", len(table)))
        fc.send(fc.ep.mav.param_request_read_encode(7, 1, b"SERIAL1_BAUD", -1))
        assert _values(fc, 0.5) == []
        # What check asks for by name when a list stays incomplete.
        got = S.ParamRead()
        fc.read_names(got, ["SCR_ENABLE", "DPC_BOOT", "NO_SUCH_PARAM"])
        assert got.values == {"SCR_ENABLE": 1.0, "DPC_BOOT": float(r.v.session)} and got.indices == set()
    finally:
        fc.close()


def test_param_set_round_trip(running, key_file, capsys):
    key = L.load_key(key_file)
    r = running(key)
    watcher = _client(r.url, key)  # a second ground station sees the echo too
    fc = _client(r.url, key)
    try:
        assert watcher.read_one("SYSID_THISMAV") is not None  # now a peer of the vehicle
        m = fc.set_param("SCHED_LOOP_RATE", 300.7, TYPE_INT16)
        assert m is not None and m.param_value == 300.0 and m.param_index == 65535 and m.param_type == TYPE_INT16
        assert any(S._param_id(w) == "SCHED_LOOP_RATE" and w.param_value == 300.0 for w in _values(watcher, 0.3))
        assert fc.read_one("SCHED_LOOP_RATE").param_value == 300.0
        assert r.v.parameters["SCHED_LOOP_RATE"] == (300.0, TYPE_INT16)
        # AP_Param::set_float: 2.999 rounds to 3 (+0.01 before truncation), -1.999 to -2,
        # INT8 clamps to 127, REAL32 keeps the float.
        assert fc.set_param("DPC_FS_ACT", 0.999, TYPE_REAL32).param_value == pytest.approx(0.999)
        assert fc.set_param("FRAME_TYPE", 2.999, TYPE_INT8).param_value == 3.0
        assert fc.set_param("DPC_CHAN", -1.999, TYPE_REAL32).param_value == pytest.approx(-1.999)
        assert fc.set_param("FS_CRASH_CHECK", -1.999, TYPE_INT8).param_value == -2.0
        assert fc.set_param("FS_CRASH_CHECK", 300, TYPE_INT8).param_value == 127.0
        # Unknown names and NaN are ignored: no echo, nothing stored.
        assert fc.set_param("NO_SUCH_PARAM", 1.0, TYPE_REAL32, timeout_s=0.5) is None
        assert fc.set_param("MOT_SPIN_MIN", math.nan, TYPE_REAL32, timeout_s=0.5) is None
        assert r.v.parameters["MOT_SPIN_MIN"][0] == pytest.approx(0.15)
        assert "NO_SUCH_PARAM" not in r.v.parameters
    finally:
        fc.close()
        watcher.close()
    assert r.v.counters["param_sets"] == 6
    # The check now sees what was set.
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    wrong = {x["name"]: x for x in rep["requirements"] if x["status"] != "ok"}
    assert rc == 1 and set(wrong) == {"SCHED_LOOP_RATE", "FRAME_TYPE", "FS_CRASH_CHECK", "DPC_FS_ACT", "DPC_CHAN"}
    assert wrong["SCHED_LOOP_RATE"]["value"] == 300.0


# --- check --------------------------------------------------------------------------------------

def test_check_all_ok(running, key_file, capsys):
    r = running(L.load_key(key_file))
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    assert rc == 0 and rep["ok"]
    reqs, _ = S.load_requirements()
    assert [x["name"] for x in rep["requirements"]] == [q.name for q in reqs]
    assert all(x["status"] == "ok" for x in rep["requirements"])
    assert rep["parameters_read"] == rep["param_count"] == len(sim_table())
    assert rep["signing"]["status"] == "ok" and rep["signing"]["unsigned"] == 0
    # The text report: one line per requirement, then the summary.
    assert V.main(["check", "--connect", r.url, "--key", str(key_file)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(reqs) + 2 and lines[-1].startswith(f"all set: {len(reqs)} ok, 0 wrong, 0 missing")
    assert "ok       FS_CRASH_CHECK = 0" in lines


def test_check_names_a_wrong_parameter_and_its_fix(running, key_file, tmp_path, capsys):
    table = [(n, 1.0 if n == "FS_CRASH_CHECK" else v) for n, v in sim_table()]
    r = running(L.load_key(key_file), params_file=write_parm(tmp_path / "p.parm", table))
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    bad = [x for x in rep["requirements"] if x["status"] != "ok"]
    assert rc == 1 and not rep["ok"] and len(bad) == 1
    assert bad[0]["name"] == "FS_CRASH_CHECK" and bad[0]["status"] == "wrong" and bad[0]["value"] == 1.0
    assert rep["counts"] == {"ok": len(rep["requirements"]) - 1, "wrong": 1, "missing": 0}
    assert V.main(["check", "--connect", r.url, "--key", str(key_file)]) == 1
    out = capsys.readouterr().out
    assert "WRONG    FS_CRASH_CHECK = 1 (required 0): set FS_CRASH_CHECK to 0" in out
    assert "NOT READY" in out.splitlines()[-1]


def test_check_names_a_missing_parameter(running, key_file, tmp_path, capsys):
    table = [(n, v) for n, v in sim_table() if n != "SCR_ENABLE"]
    r = running(L.load_key(key_file), params_file=write_parm(tmp_path / "p.parm", table))
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    bad = [x for x in rep["requirements"] if x["status"] != "ok"]
    assert rc == 1 and [(x["name"], x["status"]) for x in bad] == [("SCR_ENABLE", "missing")]
    assert V.main(["check", "--connect", r.url, "--key", str(key_file)]) == 1
    assert "MISSING  SCR_ENABLE (required 1): set SCR_ENABLE to 1 and reboot" in capsys.readouterr().out


def test_check_fetches_the_values_a_lossy_link_dropped(running, key_file, capsys):
    r = running(L.load_key(key_file), param_list_skip_every=3)
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    n = len(sim_table())
    assert (n + 1) // 3 > S.REQUEST_BATCH  # more than one batch of PARAM_REQUEST_READ
    assert rc == 0 and rep["parameters_read"] == n and rep["retried"] == (n + 1) // 3  # indices 2, 5, ...
    assert rep["list_complete"]


def test_check_reports_a_flight_controller_that_does_not_sign(running, key_file, capsys):
    r = running(None)
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    assert rc == 1 and rep["signing"]["status"] == "wrong" and "does not sign" in rep["signing"]["fix"]
    assert all(x["status"] == "ok" for x in rep["requirements"])
    rc, rep = run_check(capsys, r.url, "--insecure")
    assert rc == 0 and rep["signing"] is None


def test_check_of_a_signed_vehicle_without_its_key_gets_no_reply(running, key_file, tmp_path, capsys):
    r = running(L.load_key(key_file))
    rc = V.main(["check", "--connect", r.url, "--insecure", "--timeout", "0.5"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "no PARAM_VALUE" in err
    other = tmp_path / "other.key"
    L.write_key(other)
    assert V.main(["check", "--connect", r.url, "--key", str(other), "--timeout", "0.5"]) == 1


# --- SETUP_SIGNING and provision-key ------------------------------------------------------------

def test_provision_key_then_signed_commands_are_accepted_and_unsigned_refused(running, key_file, capsys):
    from dapcf.vehicles import load_vehicle

    r = running(None)  # a new flight controller: no key yet
    rc = V.main(["provision-key", "--connect", r.url, "--key", str(key_file), "--trusted", "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["signed_exchange"] and rep["unsigned_still_answered"] is False
    rec = r.v.counters
    assert rec["signing"] and rec["setup_signing"] >= 1
    key = L.load_key(key_file)
    vp = load_vehicle()
    hover = vp.hover_thrust_per_rotor_N()
    with L.VehicleLink(r.url, key, vp) as lk:  # waits for a heartbeat signed with the key
        for _ in range(20):
            lk.send_command_now(np.full(4, hover))
            time.sleep(0.005)
        time.sleep(0.05)
        accepted = r.v.commands_accepted
        assert accepted >= 15 and any(text == "companion took control" for _, text in r.v.events)
        # An unsigned sender is refused now: nothing accepted, counted as unsigned.
        before = r.v.counters["rejected_unsigned"]
        nokey = L.Endpoint(("127.0.0.1", 0), None, L.COMPANION_SYSID, L.COMPANION_COMPID)
        try:
            for k in range(10):
                nokey.send(L.encode_rotor_command(nokey.mav, 10_000 + k, [hover] * 4, vp.rotor_thrust_max_N,
                                                  time.monotonic(), session=(r.v.session, 99)), ("127.0.0.1", r.port))
            time.sleep(0.1)
        finally:
            nokey.close()
        assert r.v.counters["rejected_unsigned"] >= before + 10
        assert r.v.counters["companion_session"] != 99
    # check agrees: the vehicle signs with the key.
    rc, rep = run_check(capsys, r.url, "--key", str(key_file))
    assert rc == 0 and rep["signing"]["status"] == "ok"


def test_setup_signing_as_ardupilot_handles_it(running, key_file):
    key = L.load_key(key_file)
    r = running(key)
    nokey = _client(r.url, None)
    signed = _client(r.url, key)
    try:
        # On a telemetry link with a key, an unsigned SETUP_SIGNING is refused like any frame.
        nokey.send(nokey.ep.mav.setup_signing_encode(1, 1, [7] * 32, L.signing_timestamp_now()))
        time.sleep(0.2)
        assert r.v.counters["setup_signing"] == 0 and signed.read_one("SYSID_THISMAV") is not None
        # Signed with the current key it is taken, for this system or broadcast (0), not another.
        signed.send(signed.ep.mav.setup_signing_encode(9, 1, [7] * 32, L.signing_timestamp_now()))
        time.sleep(0.2)
        assert r.v.counters["setup_signing"] == 0
        new_key = bytes([7] * 32)
        signed.send(signed.ep.mav.setup_signing_encode(0, 0, list(new_key), L.signing_timestamp_now()))
        time.sleep(0.2)
        assert r.v.counters["setup_signing"] == 1
        assert signed.read_one("SYSID_THISMAV", timeout_s=0.5) is None  # the old key no longer works
        fresh = S.FcClient(r.url, new_key, strict_signing=True)
        try:
            m = fresh.read_one("SYSID_THISMAV")
            assert m is not None and m._signed
            # The vehicle signs from initial_timestamp + 1 minute on (load_signing_key).
            tstamp = int.from_bytes(bytes(m._msgbuf[-12:-6]), "little")
            assert tstamp >= L.signing_timestamp_now() + 60 * 100_000 - 5 * 100_000
            # An all-zero key with timestamp 0 turns signing off.
            fresh.send(fresh.ep.mav.setup_signing_encode(1, 1, [0] * 32, 0))
            time.sleep(0.2)
        finally:
            fresh.close()
        assert not r.v.counters["signing"]
        m = nokey.read_one("SYSID_THISMAV")
        assert m is not None and not m._signed
    finally:
        nokey.close()
        signed.close()


def test_provision_key_needs_a_trusted_link_and_a_usable_key(running, key_file, tmp_path, capsys):
    r = running(None)
    rc = V.main(["provision-key", "--connect", r.url, "--key", str(key_file)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--trusted" in err
    assert r.v.counters["setup_signing"] == 0
    zero = tmp_path / "zero.key"
    zero.write_text("00" * 32 + "\n")
    rc = V.main(["provision-key", "--connect", r.url, "--key", str(zero), "--trusted"])
    err = capsys.readouterr().err
    assert rc == 2 and "all-zero key" in err and r.v.counters["setup_signing"] == 0


def test_provision_key_over_a_signed_link_needs_the_current_key(running, key_file, tmp_path, capsys):
    r = running(L.load_key(key_file))
    new = tmp_path / "new.key"
    L.write_key(new)
    rc = V.main(["provision-key", "--connect", r.url, "--key", str(new), "--trusted", "--timeout", "0.6"])
    assert rc == 1 and "--current-key" in capsys.readouterr().err
    assert V.main(["provision-key", "--connect", r.url, "--key", str(new), "--trusted",
                   "--current-key", str(key_file)]) == 0
    capsys.readouterr()
    rc, rep = run_check(capsys, r.url, "--key", str(new))
    assert rc == 0


def test_on_the_usb_port_an_unsigned_setup_signing_rekeys_and_commands_are_refused(running, key_file, tmp_path,
                                                                                   capsys):
    from dapcf.vehicles import load_vehicle

    r = running(L.load_key(key_file), usb=True)
    # ArduPilot accepts unsigned frames on channel 0 whatever the key: the check answers unsigned.
    rc, rep = run_check(capsys, r.url, "--insecure")
    assert rc == 0
    new = tmp_path / "new.key"
    L.write_key(new)
    rc = V.main(["provision-key", "--connect", r.url, "--key", str(new), "--trusted", "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["unsigned_still_answered"] is True
    rc, rep = run_check(capsys, r.url, "--key", str(new))
    assert rc == 0 and rep["signing"]["status"] == "ok"
    # The script refuses rotor commands from USB, signed ones too.
    vp = load_vehicle()
    with L.VehicleLink(r.url, L.load_key(new), vp) as lk:
        for _ in range(10):
            lk.send_command_now(np.full(4, vp.hover_thrust_per_rotor_N()))
            time.sleep(0.005)
        time.sleep(0.05)
    assert r.v.commands_accepted == 0 and r.v.counters["commands_rejected"] >= 10 and r.v.mode == "hold"


# --- bad input -----------------------------------------------------------------------------------

@pytest.fixture
def special_files(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    return {"/dev/zero": "is a device", str(fifo): "is a FIFO", str(tmp_path): "is a directory"}


@pytest.mark.parametrize("cmd", ["vehicle", "check", "provision-key"])
def test_key_pointing_at_a_special_file_is_one_line_exit_2(cmd, special_files, capsys):
    for path, what in special_files.items():
        t0 = time.monotonic()
        if cmd == "vehicle":
            argv = ["--key", path, "--duration", "1"]
        elif cmd == "check":
            argv = ["check", "--connect", "udp:127.0.0.1:9", "--key", path]
        else:
            argv = ["provision-key", "--connect", "udp:127.0.0.1:9", "--key", path, "--trusted"]
        rc = V.main(argv)
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "--key" in err and what in err, (path, err)
        assert time.monotonic() - t0 < 5.0  # refused, not read


@pytest.mark.parametrize("argv, what", [
    (["--imu-rate", "0"], "--imu-rate"), (["--bogus"], "unrecognized arguments: --bogus"),
    (["--seed", "x"], "--seed"), (["--listen", "udp:10.0.0.1:5"], "loopback only"),
    (["check"], "--connect"), (["check", "--connect", "udp:0.0.0.0:1", "--insecure"], "loopback only"),
    (["check", "--connect", "udp:127.0.0.1:1", "--insecure", "--timeout", "0"], "--timeout"),
    (["check", "--connect", "udp:127.0.0.1:1", "--insecure", "--key", "k"], "exclude each other"),
    (["check", "--connect", "udp:127.0.0.1:1", "--insecure", "--requirements", "/dev/null/x"], "--requirements"),
    (["provision-key", "--connect", "udp:127.0.0.1:1", "--trusted"], "--key"),
    (["provision-key", "--connect", "udp:127.0.0.1:1", "--key", "/nonexistent", "--trusted"], "--key"),
])
def test_bad_arguments_are_one_line_exit_2(argv, what, capsys):
    try:
        rc = V.main(argv + (["--insecure", "--duration", "1"] if argv[0].startswith("--") else []))
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and what in err, err


def test_a_bad_params_file_is_one_line_exit_2(tmp_path, capsys):
    f = tmp_path / "p.parm"
    f.write_text("FRAME_CLASS,1\nSCR_ENABLE,yes\n")
    assert V.main(["--insecure", "--params", str(f), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--params" in err and "p.parm:2: SCR_ENABLE: 'yes' is not a number" in err
    assert V.main(["--insecure", "--params", "/dev/zero", "--duration", "1"]) == 2
    assert "is a device" in capsys.readouterr().err


# --- the commands as a user runs them -------------------------------------------------------------

def test_cli_check_against_the_cli_vehicle(key_file, tmp_path):
    table = [(n, 0.0 if n == "SCR_ENABLE" else v) for n, v in sim_table()]
    port = free_port()
    # The subprocesses import the dapcf this test imports (the installed package in CI, a source
    # tree with DAPCF_CORE_DIR in development), not the source tree, which has no built core.
    src = os.path.dirname(os.path.dirname(V.__file__))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
    veh = subprocess.Popen([sys.executable, "-m", "dapcf.vehicle", "--listen", f"udp:127.0.0.1:{port}",
                            "--key", str(key_file), "--params", str(write_parm(tmp_path / "p.parm", table)),
                            "--duration", "30"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert any("listening on" in veh.stderr.readline() for _ in range(5))
        out = subprocess.run([sys.executable, "-m", "dapcf.vehicle", "check", "--connect", f"udp:127.0.0.1:{port}",
                              "--key", str(key_file), "--json"], env=env, capture_output=True, text=True, timeout=60)
    finally:
        veh.terminate()
        veh.wait(10)
    rep = json.loads(out.stdout)
    assert out.returncode == 1, out.stderr
    assert [(x["name"], x["status"]) for x in rep["requirements"] if x["status"] != "ok"] == [("SCR_ENABLE", "wrong")]
