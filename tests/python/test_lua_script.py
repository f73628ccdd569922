"""firmware/ardupilot/dapcf_rotor.lua as ArduPilot runs it: Lua 5.3 with 32-bit integers and
floats (scripts/build-lua32.sh), under tests/lua/dapcf_rotor_harness.lua, an emulation of
ArduPilot's scripting engine (instruction budget per run, scheduling, bindings that behave as
ArduPilot's do: bad-checksum and unsigned frames delivered, overrides that expire, motor
channels that may be missing, mode changes that may fail, a uint32 millisecond clock).

Frames come from pymavlink (its own CRC and MAVLink 2 signing), so the script's CRC and SHA-256
are checked against an independent implementation. Expected PWM values come from the motor
model written out below from ArduPilot's documented semantics (Thrust_Linearization).

DAPCF_LUA_SCRIPT=FILE runs the suite against another version of the script.
"""
from __future__ import annotations

import hashlib
import math
import os
import random
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ROOT = Path(__file__).resolve().parents[2]
LUA = ROOT / "build" / "lua32" / "bin" / "lua"
LUAC = ROOT / "build" / "lua32" / "bin" / "luac"
SCRIPT = Path(os.environ.get("DAPCF_LUA_SCRIPT", ROOT / "firmware" / "ardupilot" / "dapcf_rotor.lua"))
HARNESS = ROOT / "tests" / "lua" / "dapcf_rotor_harness.lua"
KEY_FILE = "/APM/scripts/dapcf_mavlink.key"

pytestmark = pytest.mark.skipif(not LUA.exists(), reason="32-bit Lua not built (scripts/build-lua32.sh)")

KEY = bytes(range(1, 33))
COMPANION = (42, 191)
TS0 = 33_000_000_000_000          # signing timestamp, 10 us units since 2015 (mid-2025)
MODE_GUIDED_NOGPS, MODE_LAND = 20, 9
BUDGET = 10_000                    # SCR_VM_I_COUNT default


# --- frames --------------------------------------------------------------------------------------

def struct_bytes(wire: bytes) -> bytes:
    """A MAVLink 2 wire packet as ArduPilot's mavlink_message_t (what receive_chan returns):
    checksum u16, the 10 header bytes, payload in 264 bytes, ck[2], signature[13]."""
    length = wire[1]
    payload = wire[10:10 + length]
    ck = wire[10 + length:12 + length]
    sig = wire[12 + length:]
    return ck + wire[:10] + payload + b"\0" * (264 - length) + ck + sig + b"\0" * (13 - len(sig))


def resign(wire: bytes, key: bytes) -> bytes:
    """Signs a (modified) signed wire packet again: SHA-256(key + packet without signature)."""
    body = wire[:-6]
    return body + hashlib.sha256(key + body).digest()[:6]


class Companion:
    """The companion's side: SET_ACTUATOR_CONTROL_TARGET rotor commands, signed with pymavlink."""

    def __init__(self, key: bytes | None = KEY, sysid: int = COMPANION[0], compid: int = COMPANION[1],
                 link_id: int = 0, timestamp: int = TS0, boot: int = 1, session: int = 1):
        self.boot, self.session = boot, session   # the vehicle's DPC_BOOT, the companion's session
        self.mav = mavlink.MAVLink(None, sysid, compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = timestamp

    def wire(self, seq: int, thrust=(0.5, 0.5, 0.5, 0.5), motors_off: bool = False, target=(1, 1),
             time_usec: int = 1_000_000, group: int = 4, controls=None) -> bytes:
        c = list(controls) if controls is not None else \
            [*map(float, thrust), float(seq), 1.0 if motors_off else 0.0, float(self.boot), float(self.session)]
        msg = self.mav.set_actuator_control_target_encode(time_usec, group, target[0], target[1], c)
        return msg.pack(self.mav)

    def frame(self, *args, **kw) -> bytes:
        return struct_bytes(self.wire(*args, **kw))


# --- ArduPilot's motor mapping, written from its semantics ---------------------------------------

@dataclass
class Motors:
    expo: float = 0.65
    spin_min: float = 0.15
    spin_max: float = 0.95
    pwm_min: int = 1000
    pwm_max: int = 2000
    volt_ratio: float = 1.0        # filtered resting voltage / MOT_BAT_VOLT_MAX (1 = no compensation)

    def pwm(self, frac: float) -> int:
        e = max(-1.0, min(1.0, self.expo))
        v = self.volt_ratio
        lift_max = v * (1 - e) + e * v * v
        thrust = min(1.0, max(0.0, frac / lift_max))
        if e == 0:
            throttle = lift_max * thrust / v
        else:
            throttle = ((e - 1) + math.sqrt(max(0.0, (1 - e) ** 2 + 4 * e * lift_max * thrust))) / (2 * e) / v
        throttle = min(1.0, max(0.0, throttle))
        actuator = self.spin_min + (self.spin_max - self.spin_min) * throttle
        return int(self.pwm_min + (self.pwm_max - self.pwm_min) * actuator)


# --- the emulated flight controller --------------------------------------------------------------

@dataclass
class Result:
    events: list = field(default_factory=list)    # (t_ms, kind, args)
    states: dict = field(default_factory=dict)    # label -> (t_ms, [out1..4], mode, armed)
    stdout: str = ""

    def kind(self, kind: str) -> list:
        return [e for e in self.events if e[1] == kind]

    def texts(self) -> list[str]:
        return [" ".join(e[2][1:]) for e in self.kind("TEXT")]

    def errors(self) -> list[str]:
        return [" ".join(e[2]) for e in self.kind("ERROR")]

    def runs(self) -> list[tuple[int, int]]:
        return [(e[0], int(e[2][0])) for e in self.kind("RUN")]

    def acks(self) -> list[tuple[int, int, float]]:
        """(channel, time_boot_ms, value) of each DPC_SEQ acknowledgement, sent either way."""
        out = []
        for _, kind, args in self.events:
            if kind == "SEND" and int(args[1]) == 251:
                t, value, name = struct.unpack("<If10s", bytes.fromhex(args[2]))
                assert name.rstrip(b"\0") == b"DPC_SEQ"
                out.append((int(args[0]), t, value))
            elif kind == "NVF" and args[0] == "DPC_SEQ":
                out.append((None, None, float(args[1])))
        return out

    def outputs(self, label: str) -> list:
        return self.states[label][1]

    def mode(self, label: str) -> int:
        return self.states[label][2]

    def armed(self, label: str) -> bool:
        return self.states[label][3]

    def rejected_reasons(self) -> str:
        return " ".join(t for t in self.texts() if t.startswith("DAPCF "))


class FC:
    """Commands for the harness; run() executes them in one Lua process."""

    def __init__(self, key: bytes | None = KEY, script: Path = SCRIPT):
        self.lines: list[str] = []
        self.script = script
        if key is not None:
            self.file(KEY_FILE, key.hex().encode() + b"\n")
        self.world("mode", MODE_GUIDED_NOGPS)

    def param(self, name, value):
        self.lines.append(f"PARAM {name} {value}")
        return self

    def world(self, *words):
        self.lines.append("WORLD " + " ".join(str(w) for w in words))
        return self

    def file(self, path: str, data: bytes):
        self.lines.append(f"FILE {path} {data.hex()}")
        return self

    def time(self, ms: int):
        self.lines.append(f"TIME {ms % (1 << 32):x}")
        return self

    def load(self):
        self.lines.append(f"LOAD {self.script}")
        return self

    def msg(self, frame: bytes, chan: int = 1):
        self.lines.append(f"MSG {chan} {frame.hex()}")
        return self

    def advance(self, ms: int):
        self.lines.append(f"ADVANCE {ms}")
        return self

    def state(self, label: str):
        self.lines.append(f"STATE {label}")
        return self

    def send(self, frame: bytes, chan: int = 1, then_ms: int = 2):
        return self.msg(frame, chan).advance(then_ms)

    def run(self) -> Result:
        p = subprocess.run([str(LUA), str(HARNESS)], input="\n".join(self.lines) + "\n", capture_output=True,
                           text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        res = Result(stdout=p.stdout)
        for line in p.stdout.splitlines():
            w = line.split()
            if w[0] == "EV":
                res.events.append((int(w[1], 16), w[2], w[3:]))
            elif w[0] == "STATE":
                outs = [x if x == "fc" else int(x) for x in w[3:7]]
                res.states[w[1]] = (int(w[2], 16), outs, int(w[7]), w[8] == "true")
        return res


def driven(outputs) -> bool:
    """The script drives all four motors (an override on each)."""
    return all(isinstance(o, int) for o in outputs)


def flying(key: bytes | None = KEY, **params) -> FC:
    fc = FC(key=key)
    for k, v in params.items():
        fc.param(k, v)
    return fc.load().advance(5)


# --- the interpreter -----------------------------------------------------------------------------

def test_lua_is_built_as_ardupilot_builds_it():
    out = subprocess.run([str(LUA), "-e", "print(math.maxinteger, 2^24 + 1 == 2^24, string.packsize('n'), _VERSION)"],
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "2147483647"      # 32-bit integers
    assert out[1] == "true"            # 32-bit floats: 2^24 + 1 rounds to 2^24
    assert out[2] == "4"
    assert out[4] == "5.3"


def test_lua_script_syntax():
    subprocess.run([str(LUAC), "-p", str(SCRIPT)], check=True)
    res = FC().load().advance(3).run()
    assert res.errors() == []


def test_harness_stops_a_script_over_its_instruction_budget(tmp_path):
    greedy = tmp_path / "greedy.lua"
    greedy.write_text("local function update() local x = 0 for i = 1, 20000 do x = x + i end return update, 1 end\n"
                      "return update, 1\n")
    res = FC(script=greedy).load().advance(3).run()
    assert any("Exceeded CPU time" in e for e in res.errors())
    assert len(res.runs()) == 2        # the chunk, then the one run that was stopped


# --- the script's own SHA-256 and CRC against hashlib and pymavlink -------------------------------

def test_sha256_matches_hashlib():
    rnd = random.Random(7)
    inputs = [b"", b"abc", bytes(55), bytes(56), bytes(64), bytes(119)] + \
             [bytes(rnd.randrange(256) for _ in range(n)) for n in rnd.sample(range(1, 200), 20)]
    lines = [f"UNITLOAD {SCRIPT}"] + [f"SHA {data.hex()}" for data in inputs]
    out = subprocess.run([str(LUA), str(HARNESS)], input="\n".join(lines) + "\n", capture_output=True, text=True,
                         check=True).stdout
    got = [line.split() for line in out.splitlines() if line.startswith("SHA ")]
    assert [g[1] for g in got] == [hashlib.sha256(d).hexdigest() for d in inputs]
    assert max(int(g[2]) for g in got) < 3600     # VM instructions per 64-byte block


def test_crc_matches_pymavlink():
    c = Companion(key=None)
    frames = [c.frame(seq, thrust=(0.1 * seq % 1, 0.2, 0.3, 0.0)) for seq in range(1, 12)]
    lines = [f"UNITLOAD {SCRIPT}"] + [f"CRC {f.hex()}" for f in frames]
    out = subprocess.run([str(LUA), str(HARNESS)], input="\n".join(lines) + "\n", capture_output=True, text=True,
                         check=True).stdout
    got = [int(line.split()[1], 16) for line in out.splitlines() if line.startswith("CRC ")]
    # ck in the struct is what pymavlink computed over the frame with #139's crc_extra
    assert got == [struct.unpack_from("<H", f, 276)[0] for f in frames]
    assert mavlink.MAVLink_set_actuator_control_target_message.crc_extra == 168


# --- the acceptance rules and failsafes (moved from test_link.py, now under 32-bit Lua) ----------

def test_lua_script_parses_commands_and_fails_safe():
    c = Companion()
    m = Motors()
    fc = flying()
    fc.send(c.frame(1, (0.0, 0.25, 0.5, 1.0))).state("first")
    fc.send(c.frame(2, (0.25,) * 4, target=(7, 1))).state("not_for_us")
    fc.send(c.frame(1, (1.0,) * 4)).state("stale")
    fc.send(c.frame(3, (0.325,) * 4)).state("third")
    fc.advance(40).state("quiet_45ms")
    fc.advance(10).state("quiet_55ms")
    fc.send(c.frame(4, (0.325,) * 4)).state("back")
    fc.param("DPC_FS_ACT", 1).advance(600).state("cut")
    fc.send(c.frame(5, (0.325,) * 4, motors_off=True)).state("after_cut")
    res = fc.run()
    assert res.errors() == []
    assert res.outputs("first") == [m.pwm(0.0), m.pwm(0.25), m.pwm(0.5), m.pwm(1.0)]
    assert res.outputs("not_for_us") == res.outputs("first")
    assert res.outputs("stale") == res.outputs("first")
    assert res.outputs("third") == [m.pwm(0.325)] * 4
    assert res.outputs("quiet_45ms") == [m.pwm(0.325)] * 4
    assert res.outputs("quiet_55ms") == ["fc"] * 4 and res.mode("quiet_55ms") == MODE_LAND
    assert res.outputs("back") == [m.pwm(0.325)] * 4 and res.mode("back") == MODE_GUIDED_NOGPS
    assert not res.armed("cut") and res.outputs("cut") == ["fc"] * 4
    assert len(res.kind("DISARM")) == 1
    assert res.outputs("after_cut") == ["fc"] * 4      # disarmed: refused
    assert [a[2] for a in res.acks()] == [1.0, 3.0, 4.0]
    assert "DAPCF" in res.rejected_reasons()


def test_motors_off_flag_stops_the_motors():
    c = Companion()
    res = flying().send(c.frame(1, (0.5,) * 4, motors_off=True)).state("off").run()
    assert res.outputs("off") == [1000] * 4


def test_commands_reach_the_motors_within_one_run_period():
    c = Companion()
    fc = flying()
    for seq in range(1, 40):
        fc.msg(c.frame(seq, (0.3 + 0.01 * seq,) * 4)).advance(2)
    res = fc.run()
    pwm_times = [e[0] for e in res.kind("PWM")]
    msg_times = [5 + 2 * i for i in range(39)]
    assert len(pwm_times) == 4 * 39
    assert all(pwm_times[4 * i] - t <= 1 for i, t in enumerate(msg_times))


# --- blockers ------------------------------------------------------------------------------------

def test_companion_clock_past_2_32_us_is_accepted():
    """time_usec above 2^32 us (72 min of companion uptime) must not stop the script."""
    c = Companion()
    fc = flying()
    fc.send(c.frame(1, (0.4,) * 4, time_usec=(1 << 32) - 1000)).state("before")
    fc.send(c.frame(2, (0.5,) * 4, time_usec=(1 << 32) + 12_345)).state("after")
    fc.send(c.frame(3, (0.6,) * 4, time_usec=(1 << 63) + 7)).state("far")
    res = fc.run()
    assert res.errors() == []
    assert driven(res.outputs("before"))
    assert driven(res.outputs("after")) and res.outputs("after") != res.outputs("before")
    assert driven(res.outputs("far")) and res.outputs("far") != res.outputs("after")


def test_forged_unsigned_frame_with_bad_checksum_is_rejected_and_the_real_stream_goes_on():
    """The issue's attack: an unsigned frame with a flipped checksum and a sequence number far
    ahead, delivered to the script by ArduPilot; then the real signed stream."""
    real, attacker = Companion(), Companion(key=None)
    forged = bytearray(attacker.frame(1000, (1.0, 0.0, 1.0, 0.0)))
    forged[275] ^= 0xFF          # ck[0] in the struct
    forged[276] ^= 0xFF
    fc = flying()
    fc.send(real.frame(10, (0.3,) * 4)).state("real")
    fc.send(bytes(forged)).state("forged")
    fc.send(real.frame(11, (0.35,) * 4)).state("real_again")
    res = fc.run()
    assert driven(res.outputs("real"))
    assert res.outputs("forged") == res.outputs("real")
    assert driven(res.outputs("real_again")) and res.outputs("real_again") != res.outputs("real")


def test_unsigned_frame_is_refused_unless_the_bench_parameter_allows_it():
    attacker = Companion(key=None)
    res = flying().send(attacker.frame(1, (0.5,) * 4)).state("unsigned").run()
    assert res.outputs("unsigned") == ["fc"] * 4
    assert "unsigned" in res.rejected_reasons()
    res = flying(DPC_BENCH=1).send(attacker.frame(1, (0.5,) * 4)).state("bench").run()
    assert driven(res.outputs("bench"))


def test_usb_channel_is_refused_unless_the_bench_parameter_allows_it():
    c = Companion()
    res = flying().send(c.frame(1, (0.5,) * 4), chan=0).state("usb").run()
    assert res.outputs("usb") == ["fc"] * 4
    assert "usb" in res.rejected_reasons()
    res = flying(DPC_BENCH=2).send(c.frame(1, (0.5,) * 4), chan=0).state("bench").run()
    assert driven(res.outputs("bench"))


def test_sender_must_match_the_parameters():
    fc = flying()
    fc.send(Companion(sysid=43).frame(1, (0.5,) * 4)).state("other_system")
    fc.send(Companion(compid=190).frame(2, (0.5,) * 4)).state("other_component")
    fc.send(Companion().frame(3, (0.5,) * 4)).state("companion")
    res = fc.run()
    assert res.outputs("other_system") == ["fc"] * 4
    assert res.outputs("other_component") == ["fc"] * 4
    assert driven(res.outputs("companion"))
    res = flying(DPC_SYSID=43).send(Companion(sysid=43).frame(1, (0.5,) * 4)).state("configured").run()
    assert driven(res.outputs("configured"))


def test_wrong_key_is_rejected():
    res = flying().send(Companion(key=bytes(32)).frame(1, (0.5,) * 4)).state("s").run()
    assert res.outputs("s") == ["fc"] * 4
    assert "signature" in res.rejected_reasons()


def test_without_a_key_file_signed_commands_are_refused():
    res = flying(key=None).send(Companion().frame(1, (0.5,) * 4)).state("s").run()
    assert res.outputs("s") == ["fc"] * 4
    assert any("key" in t for t in res.texts())


def test_a_malformed_key_file_is_reported():
    fc = FC(key=None).file(KEY_FILE, b"not a key\n").load().advance(5)
    res = fc.send(Companion().frame(1, (0.5,) * 4)).state("s").run()
    assert res.outputs("s") == ["fc"] * 4
    assert any("not a 32-byte key" in t for t in res.texts())


def test_any_changed_byte_is_rejected():
    """Header, payload, checksum, link id, timestamp and signature are all covered."""
    c = Companion()
    good = c.wire(1, (0.5,) * 4)
    rnd = random.Random(3)
    positions = sorted(set([1, 2, 4, 5, 6, 7, 8, 9, 10, 14, 30, 52, 53, len(good) - 13, len(good) - 10,
                            len(good) - 6, len(good) - 1] + rnd.sample(range(1, len(good)), 10)))
    fc = flying()
    for i, pos in enumerate(positions):
        bad = bytearray(c.wire(2 + i, (0.9,) * 4))
        bad[pos] ^= 0x04
        fc.send(struct_bytes(bytes(bad))).state(f"bad{pos}")
    fc.send(c.frame(100, (0.5,) * 4)).state("good")
    res = fc.run()
    assert res.errors() == []
    for pos in positions:
        assert res.outputs(f"bad{pos}") == ["fc"] * 4, pos
    assert driven(res.outputs("good"))


def test_checksum_is_checked_with_the_message_crc_extra():
    """A frame signed over a wrong CRC (correct signature, bad checksum) and one whose CRC used
    another message's crc_extra are rejected; the signature alone is not enough."""
    c = Companion()
    wire = bytearray(c.wire(1, (0.5,) * 4))
    n = wire[1]
    wire[10 + n] ^= 0x01
    bad_crc = resign(bytes(wire), KEY)
    wire2 = bytearray(c.wire(2, (0.5,) * 4))
    crc = mavlink.x25crc(bytes(wire2[1:10 + n]))
    crc.accumulate(bytes([170]))          # NAMED_VALUE_FLOAT's crc_extra instead of 168
    struct.pack_into("<H", wire2, 10 + n, crc.crc)
    other_extra = resign(bytes(wire2), KEY)
    res = flying().send(struct_bytes(bad_crc)).state("bad_crc").send(struct_bytes(other_extra)).state("extra").run()
    assert res.outputs("bad_crc") == ["fc"] * 4
    assert res.outputs("extra") == ["fc"] * 4
    assert "crc" in res.rejected_reasons()


def test_replayed_and_old_signing_timestamps_are_rejected():
    c = Companion()
    first = c.frame(1, (0.3,) * 4)
    fc = flying()
    fc.send(first).state("first")
    fc.send(first).state("replayed")
    # a later sequence number but a signing timestamp not newer than the link's last
    late = Companion(timestamp=TS0 - 5).frame(2, (0.6,) * 4)
    fc.send(late).state("old_timestamp")
    res = fc.run()
    assert driven(res.outputs("first"))
    assert res.outputs("replayed") == res.outputs("first")
    assert res.outputs("old_timestamp") == res.outputs("first")
    saved = [e for e in res.kind("SAVE") if e[2][0] == "DPC_SIGN_TS"]
    assert saved and int(float(saved[-1][2][1])) == TS0 >> 24


def test_signing_timestamp_floor_survives_a_reboot():
    """After a reboot (a new run with DPC_SIGN_TS as saved) a recording of an older flight is
    refused, a fresh stream is accepted."""
    fc = FC().param("DPC_SIGN_TS", (TS0 >> 24) + 2).load().advance(5)
    fc.send(Companion(timestamp=TS0).frame(1, (0.4,) * 4)).state("recording")
    fc.send(Companion(timestamp=TS0 + (3 << 24)).frame(2, (0.4,) * 4)).state("fresh")
    res = fc.run()
    assert res.outputs("recording") == ["fc"] * 4
    assert "replay" in res.rejected_reasons()
    assert driven(res.outputs("fresh"))


def test_channel_parameter_restricts_the_companion_link():
    c = Companion()
    res = flying(DPC_CHAN=2).send(c.frame(1, (0.5,) * 4), chan=1).state("other").send(
        c.frame(2, (0.5,) * 4), chan=2).state("companion").run()
    assert res.outputs("other") == ["fc"] * 4
    assert driven(res.outputs("companion"))


@pytest.mark.parametrize("index,value", [(i, v) for i in range(8) for v in (float("nan"), float("inf"), float("-inf"))]
                         + [(4, 1.5), (7, 0.0), (7, 2.5), (7, float(1 << 24))])
def test_non_finite_or_invalid_controls_are_rejected(index, value):
    """Every one of the eight control slots is checked; the same command with valid slots flies."""
    c = Companion()
    controls = [0.5, 0.5, 0.5, 0.5, 1.0, 0.0, 1.0, 1.0]
    good = c.frame(1, controls=controls)
    controls[index] = value
    res = flying().send(c.frame(1, controls=controls)).state("s").send(good).state("good").run()
    assert res.outputs("s") == ["fc"] * 4
    assert driven(res.outputs("good"))


# --- the motor mapping ---------------------------------------------------------------------------

def test_zero_thrust_idles_at_spin_min():
    res = flying().send(Companion().frame(1, (0.0,) * 4)).state("s").run()
    assert res.outputs("s") == [1150] * 4            # MOT_SPIN_MIN 0.15 of 1000..2000


@pytest.mark.parametrize("expo", [0.65, 0.3, 0.0, -0.3, -1.0])
def test_thrust_curve_matches_copter(expo):
    fracs = [0.0, 0.05, 0.2, 0.45, 0.7, 0.95, 1.0]
    m = Motors(expo=expo)
    c = Companion()
    fc = flying(MOT_THST_EXPO=expo)
    for i in range(0, len(fracs), 4):
        quad = (fracs[i:i + 4] + [0.0] * 4)[:4]
        fc.send(c.frame(1 + i, quad)).state(f"s{i}")
    res = fc.run()
    for i in range(0, len(fracs), 4):
        quad = (fracs[i:i + 4] + [0.0] * 4)[:4]
        got = res.outputs(f"s{i}")
        assert all(abs(g - m.pwm(f)) <= 1 for g, f in zip(got, quad)), (expo, quad, got)


def test_negative_expo_is_not_linear():
    res = flying(MOT_THST_EXPO=-0.5).send(Companion().frame(1, (0.25,) * 4)).state("s").run()
    linear = Motors(expo=0.0).pwm(0.25)
    assert abs(res.outputs("s")[0] - Motors(expo=-0.5).pwm(0.25)) <= 1
    assert res.outputs("s")[0] < linear - 30


def test_pwm_range_falls_back_to_the_throttle_channel_when_mot_pwm_is_zero():
    m = Motors(pwm_min=1100, pwm_max=1900)
    res = flying(MOT_PWM_MIN=0, MOT_PWM_MAX=0).send(Companion().frame(1, (0.0, 0.3, 0.6, 1.0))).state("s").run()
    assert res.outputs("s") == [m.pwm(0.0), m.pwm(0.3), m.pwm(0.6), m.pwm(1.0)]
    m = Motors(pwm_min=1050, pwm_max=1950)
    res = flying(MOT_PWM_MIN=0, MOT_PWM_MAX=0, RCMAP_THROTTLE=1, RC1_MIN=1050, RC1_MAX=1950).send(
        Companion().frame(1, (0.5,) * 4)).state("s").run()
    assert res.outputs("s") == [m.pwm(0.5)] * 4


def test_battery_voltage_compensation():
    """4S pack at 14.0 V (resting) with MOT_BAT_VOLT_MAX 16.8, MIN 13.2: after the 0.5 Hz filter
    settles, the same thrust needs more throttle; a full pack needs none."""
    c = Companion()
    fc = FC().param("MOT_BAT_VOLT_MAX", 16.8).param("MOT_BAT_VOLT_MIN", 13.2).world("volt", 14.0).load()
    fc.advance(3000).send(c.frame(1, (0.0, 0.3, 0.5, 0.8))).state("settled")
    fc.world("volt", 16.8).advance(3000).send(c.frame(2, (0.0, 0.3, 0.5, 0.8))).state("full")
    fc.world("volt", 10.0).advance(3000).send(c.frame(3, (0.5,) * 4)).state("below_min")
    res = fc.run()
    low = Motors(volt_ratio=14.0 / 16.8)
    got = res.outputs("settled")
    assert all(abs(g - low.pwm(f)) <= 1 for g, f in zip(got, (0.0, 0.3, 0.5, 0.8))), got
    assert got[2] > Motors().pwm(0.5) + 20
    assert all(abs(g - Motors().pwm(f)) <= 1 for g, f in zip(res.outputs("full"), (0.0, 0.3, 0.5, 0.8)))
    clamped = Motors(volt_ratio=13.2 / 16.8)   # resting voltage limited to MOT_BAT_VOLT_MIN
    assert abs(res.outputs("below_min")[0] - clamped.pwm(0.5)) <= 1


def test_battery_filter_is_copters_half_hertz_low_pass():
    c = Companion()
    fc = FC().param("MOT_BAT_VOLT_MAX", 16.8).param("MOT_BAT_VOLT_MIN", 13.2).world("volt", 16.8).load()
    fc.advance(1000).world("volt", 14.0).advance(318).send(c.frame(1, (0.5,) * 4), then_ms=1).state("one_tau")
    res = fc.run()
    ratio = 1 - (1 - 14.0 / 16.8) * (1 - math.exp(-1.0))   # one time constant, 1/(2 pi 0.5 Hz)
    assert abs(res.outputs("one_tau")[0] - Motors(volt_ratio=ratio).pwm(0.5)) <= 2


# --- vehicle state -------------------------------------------------------------------------------

def test_emergency_stop_overrides_are_replaced_and_commands_refused():
    c = Companion()
    fc = flying()
    fc.send(c.frame(1, (0.6,) * 4)).state("flying")
    fc.world("estop", 1).advance(1).state("estop")
    fc.send(c.frame(2, (0.6,) * 4)).state("estop_cmd")
    fc.advance(60).state("estop_later")
    fc.world("estop", 0).send(c.frame(3, (0.6,) * 4)).state("released")
    res = fc.run()
    assert res.outputs("estop") == [1000] * 4          # our overrides replaced by MOT_PWM_MIN at once
    assert res.outputs("estop_cmd") == [1000] * 4
    assert res.outputs("estop_later") == ["fc"] * 4
    assert res.outputs("released") == [Motors().pwm(0.6)] * 4
    assert "estop" in " ".join(res.texts())


def test_disarmed_vehicle_is_not_driven():
    c = Companion()
    res = FC().world("armed", 0).load().advance(5).send(c.frame(1, (0.6,) * 4)).state("disarmed").run()
    assert res.outputs("disarmed") == ["fc"] * 4
    assert res.kind("PWM") == []
    assert "disarmed" in res.rejected_reasons()


def test_disarm_while_flying_stops_our_overrides():
    c = Companion()
    res = flying().send(c.frame(1, (0.6,) * 4)).world("armed", 0).advance(1).state("s").run()
    assert res.outputs("s") == [1000] * 4


def test_a_mode_change_by_the_pilot_or_copter_hands_the_motors_back():
    """Only in DPC_MODE (GUIDED_NOGPS) do commands drive the motors; after a switch to another mode
    the last setpoint runs out (no stop) and Copter flies; back in the mode, commands apply again."""
    c = Companion()
    m = Motors()
    fc = flying()
    fc.send(c.frame(1, (0.5,) * 4)).state("guided")
    fc.world("mode", 5).send(c.frame(2, (0.6,) * 4)).state("loiter")
    fc.advance(60).state("loiter_later")
    fc.world("mode", MODE_GUIDED_NOGPS).send(c.frame(3, (0.6,) * 4)).state("back")
    res = fc.run()
    assert res.outputs("guided") == [m.pwm(0.5)] * 4
    assert res.outputs("loiter") == [m.pwm(0.5)] * 4          # not stopped, not the new command
    assert res.outputs("loiter_later") == ["fc"] * 4
    assert res.outputs("back") == [m.pwm(0.6)] * 4
    assert "mode" in res.rejected_reasons()
    res = flying(DPC_MODE=-1).world("mode", 5).send(c.frame(1, (0.5,) * 4)).state("any").run()
    assert res.outputs("any") == [m.pwm(0.5)] * 4


def test_missing_motor_channel_is_reported_and_nothing_driven():
    c = Companion()
    fc = FC().world("missing", 3, 1).load().advance(5)
    res = fc.send(c.frame(1, (0.6,) * 4)).advance(1000).state("s").run()
    assert res.kind("PWM") == []
    assert "motor3_missing" in res.rejected_reasons()


def test_failed_land_is_reported_and_retried():
    c = Companion()
    fc = flying().world("modefail", MODE_LAND, 1)
    fc.send(c.frame(1, (0.5,) * 4)).advance(100).state("refused")
    fc.world("modefail", MODE_LAND, 0).advance(150).state("landed")
    res = fc.run()
    assert res.mode("refused") == MODE_GUIDED_NOGPS
    assert any("LAND refused" in t for t in res.texts())
    assert "land_failed" in res.rejected_reasons()
    assert res.mode("landed") == MODE_LAND


def test_failed_mode_restore_is_reported():
    c = Companion()
    fc = flying().world("modefail", MODE_GUIDED_NOGPS, 1)
    fc.send(c.frame(1, (0.5,) * 4)).advance(100).state("land")
    fc.send(c.frame(2, (0.5,) * 4)).advance(1100).state("back")
    res = fc.run()
    assert res.mode("land") == MODE_LAND
    assert any("not restored" in t for t in res.texts())
    assert "mode_restore_failed" in res.rejected_reasons()


def test_acknowledgements_on_the_command_channel_and_a_full_queue_is_reported():
    c = Companion()
    fc = flying()
    fc.send(c.frame(7, (0.5,) * 4), chan=2)
    fc.world("txfull", 2, 1).send(c.frame(8, (0.5,) * 4), chan=2).advance(1000)
    res = fc.run()
    acks = res.acks()
    assert [(a[0], a[2]) for a in acks] == [(2, 7.0)]
    assert "ack_full" in res.rejected_reasons()


def test_superseded_commands_are_counted_and_the_newest_applied():
    c = Companion()
    fc = flying()
    for seq in range(1, 6):
        fc.msg(c.frame(seq, (0.1 * seq,) * 4))
    fc.advance(2).state("s").advance(1000)
    res = fc.run()
    assert res.outputs("s") == [Motors().pwm(0.5)] * 4
    assert "superseded 4" in res.rejected_reasons()


def test_millisecond_clock_past_2_31():
    """ArduPilot's millis():toint() goes negative after 24.8 days; timeouts and acks still hold."""
    c = Companion()
    m = Motors()
    fc = FC().time((1 << 31) - 30).load().advance(5)
    for seq in range(1, 30):
        fc.send(c.frame(seq, (0.4,) * 4))
    fc.state("across").advance(45).state("quiet_45").advance(10).state("quiet_55")
    res = fc.run()
    assert res.errors() == []
    assert res.states["across"][0] > (1 << 31)
    assert res.outputs("across") == [m.pwm(0.4)] * 4
    assert res.outputs("quiet_45") == [m.pwm(0.4)] * 4
    assert res.mode("quiet_55") == MODE_LAND
    assert res.acks()
    times = [a[1] for a in res.acks() if a[1] is not None]    # time_boot_ms of the acks we packed
    assert all((1 << 31) - 30 < t < (1 << 31) + 100 for t in times)


# --- instruction budget --------------------------------------------------------------------------

def test_instruction_budget_per_run():
    """Every run stays well inside SCR_VM_I_COUNT: commands at 500 Hz, a burst of a full queue,
    traffic to reject."""
    c = Companion()
    attacker = Companion(key=None)
    fc = flying()
    for seq in range(1, 201):
        fc.msg(c.frame(seq, (0.3 + 0.001 * seq,) * 4)).advance(2)
    for seq in range(201, 217):             # 16 queued at once (the queue's length)
        fc.msg(c.frame(seq, (0.4,) * 4))
    fc.advance(3)
    for seq in range(217, 233):             # junk mixed with one real command
        fc.msg(attacker.frame(seq, (1.0,) * 4))
    fc.msg(c.frame(233, (0.4,) * 4)).advance(3)
    # worst case: a full queue whose newest frame passes the header checks but not the CRC
    for seq in range(234, 249):
        fc.msg(c.frame(seq, (0.4,) * 4))
    for seq in (249,):
        bad = bytearray(c.frame(seq, (0.4,) * 4))
        bad[276] ^= 0x01
        fc.msg(bytes(bad))
    fc.advance(1000)
    res = fc.run()
    assert "crc 1" in res.rejected_reasons() and "superseded 14" in res.rejected_reasons()
    assert res.errors() == []
    runs = res.runs()[1:]                   # without the chunk's load
    busy = [n for _, n in runs if n > 400]
    assert max(n for _, n in runs) < 0.6 * BUDGET
    # per command: the runs at one command's millisecond summed (both halves of the verification)
    per_ms: dict[int, int] = {}
    for t, n in runs:
        per_ms[t] = per_ms.get(t, 0) + n
    per_cmd = [per_ms[t] for t in sorted(per_ms) if per_ms[t] > 400][:200]
    assert len(per_cmd) == 200
    print(f"\nVM instructions per run: max {max(n for _, n in runs)}, busy runs mean {sum(busy) / len(busy):.0f}; "
          f"per command (two runs) mean {sum(per_cmd) / len(per_cmd):.0f}, max {max(per_cmd)}; "
          f"load {res.runs()[0][1]}")


def test_script_load_is_within_the_budget():
    res = FC().load().run()
    assert res.errors() == []
    assert res.runs()[0][1] < 0.6 * BUDGET


# --- the companion's own encoder -----------------------------------------------------------------

def test_frames_from_the_companion_encoder_are_accepted():
    link = pytest.importorskip("dapcf.link", reason="dapcf (C++ core) not importable")
    mav = mavlink.MAVLink(None, link.COMPANION_SYSID, link.COMPANION_COMPID)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = KEY, True, TS0
    frame = struct_bytes(link.encode_rotor_command(mav, 5, [2.0, 4.0, 6.0, 0.0], 8.0, 5000.0, session=(1, 77)).pack(mav))
    res = flying().send(frame).state("s").run()
    m = Motors()
    assert res.outputs("s") == [m.pwm(0.25), m.pwm(0.5), m.pwm(0.75), m.pwm(0.0)]


# --- sessions: replays across reboots, a restarted companion ---------------------------------------

def test_boot_counter_is_saved_at_load_and_announced_every_second():
    res = FC().param("DPC_BOOT", 41).load().advance(2500).run()
    assert [e[2][1] for e in res.kind("SAVE") if e[2][0] == "DPC_BOOT"] == ["42"]
    announced = [(e[0], float(e[2][1])) for e in res.kind("NVF") if e[2][0] == "DPC_BOOT"]
    assert [v for _, v in announced] == [42.0] * 3          # at load, then once a second
    assert all(1000 <= b[0] - a[0] <= 1002 for a, b in zip(announced, announced[1:]))


def test_commands_recorded_in_an_earlier_boot_are_refused_after_a_reboot():
    """The issue's attack: signed commands captured in one boot and replayed after a reboot with
    the same key. Their signatures hold and their timestamps pass DPC_SIGN_TS (saved at a 168 s
    granularity), but they carry the old boot's session."""
    c = Companion(boot=1)
    recording = [c.frame(seq, (0.3 + 0.01 * seq,) * 4) for seq in range(1, 21)]
    fc = flying()
    for i, f in enumerate(recording):
        fc.send(f).state(f"live{i}")
    first = fc.run()
    assert all(driven(first.outputs(f"live{i}")) for i in range(len(recording)))
    saved = {e[2][0]: e[2][1] for e in first.kind("SAVE")}
    assert saved["DPC_BOOT"] == "1"

    fc = FC().param("DPC_BOOT", saved["DPC_BOOT"]).param("DPC_SIGN_TS", saved["DPC_SIGN_TS"]).load().advance(5)
    for i, f in enumerate(recording):
        fc.send(f).state(f"replay{i}")
    fc.send(Companion(boot=2, timestamp=TS0 + 100_000).frame(1, (0.45,) * 4)).state("fresh").advance(1100)
    res = fc.run()
    assert all(res.outputs(f"replay{i}") == ["fc"] * 4 for i in range(len(recording)))
    sessions = [int(w[i + 1]) for w in (t.split() for t in res.texts() if t.startswith("DAPCF "))
                for i in range(len(w) - 1) if w[i] == "session"]
    assert sum(sessions) == len(recording)                  # each one refused for its session
    assert res.outputs("fresh") == [Motors().pwm(0.45)] * 4   # the companion, bound to boot 2


def test_a_restarted_companion_takes_over_and_its_old_stream_is_refused():
    """A restarted companion: a new session, its sequence from 1 again, a later signing clock. It
    takes over on its first verified command; the old session's frames are then refused by
    their signing timestamps, and a forged frame with a new session changes nothing."""
    m = Motors()
    old = Companion(session=5)
    fc = flying()
    for seq in range(1, 31):
        fc.send(old.frame(seq, (0.3,) * 4))
    fc.state("old")
    new = Companion(session=9, timestamp=TS0 + 1_000_000)    # 10 s later
    fc.send(new.frame(1, (0.5,) * 4)).state("new_first")
    fc.send(new.frame(2, (0.55,) * 4)).state("new_second")
    fc.send(old.frame(31, (0.9,) * 4)).state("old_again")
    fc.send(Companion(key=bytes(32), session=11, timestamp=TS0 + 2_000_000).frame(1, (0.9,) * 4)).state("forged")
    fc.send(Companion(session=9, timestamp=TS0 + 3_000_000).frame(2, (0.9,) * 4)).state("stale_seq")
    fc.send(new.frame(3, (0.6,) * 4)).state("new_third").advance(1100)
    res = fc.run()
    assert res.outputs("old") == [m.pwm(0.3)] * 4
    assert res.outputs("new_first") == [m.pwm(0.5)] * 4
    assert res.outputs("new_second") == [m.pwm(0.55)] * 4
    assert res.outputs("old_again") == [m.pwm(0.55)] * 4
    assert res.outputs("forged") == [m.pwm(0.55)] * 4
    assert res.outputs("stale_seq") == [m.pwm(0.55)] * 4     # the forged session did not reset it
    assert res.outputs("new_third") == [m.pwm(0.6)] * 4
    assert any("companion session 9 took over" in t for t in res.texts())
    reasons = res.rejected_reasons()
    assert "replay" in reasons and "signature" in reasons and "stale" in reasons
