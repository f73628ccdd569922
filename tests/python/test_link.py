"""The vehicle link: frames, signing, attacker and malformed traffic, failsafes, the Lua
script against a stub of ArduPilot's scripting API, the stock-firmware fallback, MAVProxy, and
(real time, ~18 s each) end-to-end tunnel flights over MAVLink (Lua script and stock firmware)
and ~9 s hovers in open space. All traffic on 127.0.0.1."""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from dapcf import link as L
from dapcf.link import mavlink

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


# --- frames ----------------------------------------------------------------------------------

def test_frames_known_cases():
    # East in ENU is +y; in NED it is +y (east) as well, and up is -z (down negative).
    assert np.allclose(L.enu_to_ned([0.0, 1.0, 2.0]), [1.0, 0.0, -2.0])
    assert np.allclose(L.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    # Level, facing east (ENU yaw 0: x forward = east) is NED yaw +90°.
    q = L.quat_flu_enu_to_frd_ned([1.0, 0.0, 0.0, 0.0])
    r, p, y = L.euler_zyx(q)
    assert abs(r) < 1e-12 and abs(p) < 1e-12 and abs(y - math.pi / 2) < 1e-12
    # Facing north (ENU yaw +90°) is NED yaw 0.
    q = L.quat_flu_enu_to_frd_ned([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    assert abs(L.euler_zyx(q)[2]) < 1e-12
    # Nose up (pitch up about FLU y, which points left: positive rotation about y pitches nose
    # down in FLU) — check via a vector instead: the body x axis maps consistently.
    a = 0.3
    q_enu = np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])
    x_enu = L._rotation(q_enu) @ np.array([1.0, 0, 0])
    x_ned = L._rotation(L.quat_flu_enu_to_frd_ned(q_enu)) @ L.flu_to_frd([1.0, 0, 0])
    assert np.allclose(L.enu_to_ned(x_enu), x_ned)


@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4), st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_frames_rotate_vectors_consistently(qv, v):
    q = np.asarray(qv)
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    v = np.asarray(v)
    q2 = L.quat_flu_enu_to_frd_ned(q)
    # R_NED_FRD · v_FRD == ENU→NED of R_ENU_FLU · v_FLU
    assert np.allclose(L._rotation(q2) @ L.flu_to_frd(v), L.enu_to_ned(L._rotation(q) @ v), atol=1e-9)
    q3 = L.quat_frd_ned_to_flu_enu(q2)
    assert np.allclose(L._rotation(q3), L._rotation(q), atol=1e-9)


@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4), st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_cpp_frames_match_the_python_ones(qv, v):
    from dapcf import _core

    q = np.asarray(qv)
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    assert np.allclose(_core.quat_flu_enu_to_frd_ned(q), L.quat_flu_enu_to_frd_ned(q), atol=1e-12)
    assert np.allclose(_core.enu_to_ned(v), L.enu_to_ned(v)) and np.allclose(_core.flu_to_frd(v), L.flu_to_frd(v))


# --- keys, signing, malformed packets -----------------------------------------------------------

def test_load_key_formats(tmp_path):
    k = os.urandom(32)
    (tmp_path / "hex").write_text(k.hex() + "\n")
    (tmp_path / "raw").write_bytes(k)
    (tmp_path / "pass").write_text("correct horse\n")
    assert L.load_key(tmp_path / "hex") == k
    assert L.load_key(tmp_path / "raw") == k
    assert len(L.load_key(tmp_path / "pass")) == 32
    with pytest.raises(FileNotFoundError):
        L.resolve_key(str(tmp_path / "missing"), insecure=False)
    assert L.resolve_key(None, insecure=True) is None


def test_loopback_only():
    with pytest.raises(ValueError):
        L.parse_address("udp:0.0.0.0:14550")
    with pytest.raises(ValueError):
        L.parse_address("tcp:127.0.0.1:1")
    assert L.parse_address("udp:127.0.0.1:14550") == ("127.0.0.1", 14550)


def _pair(key_rx, key_tx, allow_unsigned=False):
    rx = L.Endpoint(("127.0.0.1", 0), key_rx, 1, 1, allow_unsigned=allow_unsigned)
    tx = L.Endpoint(("127.0.0.1", 0), key_tx, 42, 191)
    return rx, tx


def _cmd(ep, seq, frac=0.3):
    return L.encode_rotor_command(ep.mav, seq, [frac * 8.0] * 4, 8.0, time.monotonic())


def test_signed_commands_pass_unsigned_and_forged_are_rejected():
    key = os.urandom(32)
    rx, good = _pair(key, key)
    nokey = L.Endpoint(("127.0.0.1", 0), None, 42, 191)
    forger = L.Endpoint(("127.0.0.1", 0), os.urandom(32), 42, 191)
    try:
        ok = rx.decode_datagram(_cmd(good, 1).pack(good.mav))
        assert len(ok) == 1 and L.decode_rotor_command(ok[0]).seq == 1
        assert rx.decode_datagram(_cmd(nokey, 2).pack(nokey.mav)) == []
        assert rx.stats.rejected_unsigned == 1
        # A forged signature with a far-future timestamp must not lock the real sender out.
        forger.mav.signing.timestamp = good.mav.signing.timestamp + 10**9
        forger.mav.signing.link_id = good.mav.signing.link_id
        assert rx.decode_datagram(_cmd(forger, 3).pack(forger.mav)) == []
        assert rx.stats.rejected_signature == 1
        again = rx.decode_datagram(_cmd(good, 4).pack(good.mav))
        assert len(again) == 1
        # A replayed (old) signed packet is rejected.
        pkt = _cmd(good, 5).pack(good.mav)
        assert len(rx.decode_datagram(pkt)) == 1
        assert rx.decode_datagram(pkt) == []
    finally:
        for e in (rx, good, nokey, forger):
            e.close()


def test_malformed_and_truncated_datagrams_are_counted_and_dropped():
    key = os.urandom(32)
    rx, tx = _pair(key, key)
    try:
        pkt = bytearray(_cmd(tx, 1).pack(tx.mav))
        assert rx.decode_datagram(bytes(pkt[:20])) == []
        assert rx.stats.truncated == 1
        assert rx.decode_datagram(bytes(pkt[:5])) == []
        assert rx.stats.truncated == 2
        bad = bytearray(_cmd(tx, 2).pack(tx.mav))
        bad[15] ^= 0xFF  # payload byte: CRC fails
        assert rx.decode_datagram(bytes(bad)) == []
        assert rx.stats.malformed == 1
        assert rx.decode_datagram(b"\x00garbage") == []
        assert rx.stats.malformed == 2
        rng = np.random.default_rng(0)
        for _ in range(300):  # random junk and mutated packets never crash the parser
            p = bytearray(_cmd(tx, 3).pack(tx.mav))
            i = int(rng.integers(0, len(p)))
            p[i] = int(rng.integers(0, 256))
            rx.decode_datagram(bytes(p[: int(rng.integers(1, len(p) + 1))]))
            rx.decode_datagram(bytes(rng.integers(0, 256, int(rng.integers(1, 80)), dtype=np.uint8)))
        # Two packets in one datagram: both decoded.
        two = _cmd(tx, 10).pack(tx.mav) + _cmd(tx, 11).pack(tx.mav)
        assert [L.decode_rotor_command(m).seq for m in rx.decode_datagram(two)] == [10, 11]
    finally:
        rx.close()
        tx.close()


def test_rotor_command_acceptance_rules():
    mav = mavlink.MAVLink(None, 42, 191)
    good = L.encode_rotor_command(mav, 7, [1.0, 2.0, 3.0, 4.0], 8.0, 1.0)
    c = L.decode_rotor_command(good)
    assert c.seq == 7 and np.allclose(c.thrust_frac, [0.125, 0.25, 0.375, 0.5])
    wrong_target = L.encode_rotor_command(mav, 7, [1.0] * 4, 8.0, 1.0, target=(2, 1))
    assert L.decode_rotor_command(wrong_target) is None
    m = mav.set_actuator_control_target_encode(0, L.CMD_GROUP, 1, 1, [float("nan"), 0, 0, 0, 1, 0, 0, 0])
    assert L.decode_rotor_command(m) is None
    m = mav.set_actuator_control_target_encode(0, L.CMD_GROUP, 1, 1, [1.5, 0, 0, 0, 1, 0, 0, 0])
    assert L.decode_rotor_command(m) is None
    m = mav.set_actuator_control_target_encode(0, 0, 1, 1, [0.5, 0, 0, 0, 1, 0, 0, 0])
    assert L.decode_rotor_command(m) is None


def _capture(ep, msg_type, timeout_s=1.0):
    """The next accepted message of msg_type at a pymavlink endpoint (a fake vehicle)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        for m, _addr in ep.receive(0.05):
            if m.get_type() == msg_type:
                return m
    return None


def test_cpp_commands_decode_with_pymavlink(key_file):
    """The C++ companion's rotor command, attitude fallback and ODOMETRY as pymavlink (an
    independent MAVLink implementation with the same key) reads them."""
    from dapcf.vehicles import load_vehicle

    vp = load_vehicle()
    key = L.load_key(key_file)
    fake = L.Endpoint(("127.0.0.1", 0), key, L.VEHICLE_SYSID, L.VEHICLE_COMPID)
    url = f"udp:127.0.0.1:{fake.address[1]}"
    try:
        lk = L.VehicleLink(url, key, vp)
        seq = lk.send_command_now([1.0, 2.0, 3.0, 4.0])
        c = L.decode_rotor_command(_capture(fake, "SET_ACTUATOR_CONTROL_TARGET"))
        assert c is not None and c.seq == seq and not c.motors_off
        assert np.allclose(c.thrust_frac, np.array([1.0, 2.0, 3.0, 4.0]) / vp.rotor_thrust_max_N, atol=1e-7)
        assert fake.stats.rejected_signature == fake.stats.rejected_unsigned == 0

        # Stock-firmware fallback: more thrust on the left rotors (1 rear-left, 2 front-left)
        # lifts the left side: positive torque about x (same axis in FLU and FRD), a roll to the
        # right, a positive roll rate.
        att = L.VehicleLink(url, key, vp, params=L.LinkParams(mode="attitude"))
        hover = vp.hover_thrust_per_rotor_N()
        att.send_command_now([hover, hover + 0.2, hover + 0.2, hover])
        m = _capture(fake, "SET_ATTITUDE_TARGET")
        assert m is not None and m.type_mask == 128 and m.target_system == L.VEHICLE_SYSID
        assert m.thrust == pytest.approx((4 * hover + 0.4) / (4 * vp.rotor_thrust_max_N), rel=1e-6)
        assert m.body_roll_rate > 0.1 and abs(m.body_pitch_rate) < 1e-6
        # Body rates travel FRD: FLU pitch +0.5 (nose down) is FRD −0.5, FLU yaw +0.8 (left) FRD −0.8.
        att.send_rate_target_now([0.3, 0.5, 0.8], 0.4)
        m = _capture(fake, "SET_ATTITUDE_TARGET")
        assert m is not None and m.type_mask == 128
        assert np.allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate], [0.3, -0.5, -0.8], atol=1e-7)
        assert m.thrust == pytest.approx(0.4)

        # External odometry: ENU/FLU in, NED/FRD (velocity in the body frame) out.
        yaw = 0.3
        q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        lk.send_odometry(12.5, [1.0, 2.0, 3.0], q, [0.5, 0.0, 0.0], [0.0, 0.0, 0.1])
        o = _capture(fake, "ODOMETRY")
        assert o is not None and o.time_usec == 12_500_000
        assert np.allclose([o.x, o.y, o.z], [2.0, 1.0, -3.0], atol=1e-6)
        assert np.allclose(o.q, L.quat_flu_enu_to_frd_ned(q), atol=1e-6)
        v_body_frd = L.flu_to_frd(L._rotation(q).T @ np.array([0.5, 0.0, 0.0]))
        assert np.allclose([o.vx, o.vy, o.vz], v_body_frd, atol=1e-6)
        assert np.allclose([o.rollspeed, o.pitchspeed, o.yawspeed], [0.0, 0.0, -0.1], atol=1e-7)
    finally:
        fake.close()


def test_scan_datagrams_are_authenticated():
    key = os.urandom(32)
    pts = np.random.default_rng(1).normal(size=(100, 3))
    data = L.pack_scan(key, 3, 1.25, pts)
    seq, t, back = L.unpack_scan(key, data)
    assert seq == 3 and t == 1.25 and np.allclose(back, pts, atol=1e-6)
    assert L.unpack_scan(os.urandom(32), data) is None
    assert L.unpack_scan(key, data[:-1]) is None
    assert L.unpack_scan(key, L.pack_scan(None, 3, 1.25, pts)) is None


def test_cpp_scan_datagrams_read_by_the_python_reader():
    from dapcf import _core

    key = os.urandom(32)
    pts = np.random.default_rng(2).normal(size=(3, 50))
    data = _core.pack_scan(key, 9, 2.5, pts)
    seq, t, back = L.unpack_scan(key, data)
    assert seq == 9 and t == 2.5 and np.allclose(back, pts.T, atol=1e-5)
    assert data == L.pack_scan(key, 9, 2.5, pts.T)  # byte for byte
    assert L.unpack_scan(os.urandom(32), data) is None


def test_timesync_offset_from_the_fastest_exchange():
    ts = L.TimeSync()
    offset = 5_000_000_000  # vehicle clock ahead by 5 s
    for host0, rtt in ((1_000_000, 4_000_000), (2_000_000, 200_000), (3_000_000, 3_000_000)):
        ts.add(host0 + rtt // 2 + offset, host0, host0 + rtt)
    assert ts.rtt_ns == 200_000 and ts.offset_ns == offset
    assert ts.to_host_s(offset + 7_000_000_000, 0) == pytest.approx(7.0)


# --- the simulated vehicle over the link ---------------------------------------------------------

@pytest.fixture
def key_file(tmp_path):
    p = tmp_path / "mavlink.key"
    L.write_key(p)
    return p


def _vehicle_in_thread(key_file, **kw):
    """dapcf.vehicle in a thread of this process (the link's threads run beside it)."""
    from dapcf.vehicle import MavlinkVehicle

    port = free_port()
    v = MavlinkVehicle(f"udp:127.0.0.1:{port}", L.load_key(key_file), tunnel="straight", seed=1, **kw)
    out = {}
    th = threading.Thread(target=lambda: out.update(v.run(30.0)), daemon=True)
    th.start()
    yield v, port, out
    v.stop()
    th.join(5)


@pytest.fixture
def sim_vehicle(key_file):
    yield from _vehicle_in_thread(key_file)


def test_link_delivers_telemetry_and_commands(sim_vehicle, key_file):
    from dapcf.vehicles import load_vehicle

    v, port, _ = sim_vehicle
    vp = load_vehicle()
    with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as lk:
        ev = lk.vehicle
        hover = vp.hover_thrust_per_rotor_N()
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < 1.0:
            k += 1
            ev.send_rotor_command(0.002 * k, np.array([hover, hover + 0.1, hover, hover]))
            time.sleep(0.002)
            if k == 300:
                assert v.mode == "companion"
        st_ = ev.stats
        assert st_.imu_pushed > 250 and st_.rotor_speed_pushed > 250 and st_.odometry_pushed > 50
        assert lk.scans_rx >= 5
        # The vehicle applies exactly what was commanded (float32 of thrust / T_max).
        assert np.allclose(v.cmd_thrust, [hover, hover + 0.1, hover, hover], atol=1e-5)
        assert lk.acks > 0.9 * lk.commands_sent
        # Odometry arrives in our frames: ENU position at the vehicle's true position, its attitude.
        ev.step(0.0)
        e0 = ev.stats.epoch_monotonic_s
        time.sleep(0.05)
        fb = ev.step(time.monotonic() - e0)
        assert fb["odometry"] is not None and fb["imu"] is not None
        _t, p_W, q_WB, _v, _w = fb["odometry"]
        truth = v.state
        assert np.linalg.norm(np.asarray(p_W) - np.asarray(truth.p_W)) < 0.1
        assert abs(float(np.dot(q_WB, truth.q_WB))) > 0.99
        # Specific force along +z_B (FLU) near hover: about +g.
        assert 7.0 < fb["imu"][1][2] < 12.5


def test_emulated_mid360_packets_arrive_as_frames_with_their_point_times(key_file):
    """The vehicle's simulated Mid-360 as Livox SDK2 packets (every 10th point, 2000 per 10 Hz
    frame, 21 packets): the companion's C++ parser refuses none, assembles whole frames whose
    points carry their own times over the 0.1 s sweep, in the body frame: put into the world
    by the vehicle's true pose they lie on the tunnel's surfaces (a flipped axis moves them off
    by > 10×; the mount's own signs are the gtest's, livox_sdk2_test.cpp)."""
    from dapcf.vehicles import load_vehicle

    gen = _vehicle_in_thread(key_file, lidar_format="livox-sdk2", lidar_decimation=10)
    v, port, _ = next(gen)
    try:
        vp = load_vehicle()
        lp = L.LinkParams(lidar_input="livox-sdk2")
        with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp, params=lp) as lk:
            ev = lk.vehicle
            ev.step(0.0)
            e0 = ev.stats.epoch_monotonic_s
            scan = None
            t_end = time.monotonic() + 5.0
            while time.monotonic() < t_end and (scan is None or lk.stats["livox"]["frames"] < 8):
                time.sleep(0.02)
                fb = ev.step(time.monotonic() - e0)
                if fb["scan"] is not None:
                    scan, times, truth = fb["scan"], np.asarray(fb["scan_point_t_s"]), v.state
            lv = lk.stats["livox"]
    finally:
        next(gen, None)
    assert lv["frames"] >= 8, lv
    assert lv["accepted"] >= 20 * lv["frames"]
    for k in ("truncated", "bad_length", "bad_header", "bad_crc", "imu", "unsupported", "out_of_order",
              "lost_packets", "clock_resets"):
        assert lv[k] == 0, (k, lv)
    assert scan is not None
    t_s, pts = scan
    pts = np.asarray(pts)
    assert pts.shape[1] > 1000 and len(times) == pts.shape[1]
    # Each point at its own time over the sweep, the frame stamped at its last slot.
    assert 0.09 < times.max() - times.min() < 0.1 and times.max() <= t_s + 1e-9
    assert np.all(np.diff(times) > 0)
    # The vehicle hovers: its pose at the end of the frame holds for the whole frame (to mm).
    R = L._rotation(np.asarray(truth.q_WB))
    p_W = np.asarray(truth.p_W)[:, None] + R @ pts

    def off_surface(shift_B=np.zeros(3), flip=np.ones(3)) -> float:
        q = np.asarray(truth.p_W)[:, None] + R @ (pts * flip[:, None] + shift_B[:, None])
        return float(np.median(np.abs([v.world.signed_distance(q[:, i]) for i in range(0, q.shape[1], 4)])))

    good = off_surface()
    wrong = {"z flipped": off_surface(flip=np.array([1.0, 1.0, -1.0])),
             "x flipped": off_surface(flip=np.array([-1.0, 1.0, 1.0]))}
    print(f"median distance to the surfaces {good:.4f} m; wrong: {wrong}")
    assert good < 0.02, good
    for what, d in wrong.items():
        assert d > 5.0 * good, (what, d, good)


def _livox_packet(t_ns: int, udp_cnt: int, points_mm, interval=4800) -> bytes:
    """A Livox SDK2 type-1 point packet written from the protocol's table (Mid-360 protocol
    v1.4.10, "Point Cloud & IMU Data Protocol"), its CRC-32 by zlib: a second encoder, not ours."""
    import zlib

    data = b"".join(struct.pack("<iiiBB", int(x), int(y), int(z), 10, 0) for x, y, z in points_mm)
    stamp = struct.pack("<Q", t_ns)
    head = struct.pack("<BHHHHBBB12s", 0, 36 + len(data), interval, len(points_mm), udp_cnt, 0, 1, 0, b"\0" * 12)
    return head + struct.pack("<I", zlib.crc32(stamp + data)) + stamp + data


def test_livox_packets_from_a_second_encoder_are_read_and_other_senders_refused():
    """Packets built in Python from the protocol text reach the companion's C++ parser on its
    LiDAR socket: the frame comes out in the body frame (mount yawed +90°: the sensor's x is the
    body's y), each point at timestamp + i·interval/dot_num; packets from another address than
    --lidar-source are counted and dropped."""
    from dapcf.vehicles import load_vehicle

    port = free_port()
    lp = L.LinkParams(lidar_input="livox-sdk2", lidar_listen=f"127.0.0.1:{port}", lidar_source="127.0.0.2",
                      lidar_mount_position_B=(0.1, 0.0, 0.05), lidar_mount_rpy_deg=(0.0, 0.0, 90.0))
    lk = L.VehicleLink(f"udp:127.0.0.1:{free_port()}", None, load_vehicle(), params=lp)
    lk.start(wait_heartbeat_s=0)
    try:
        ev = lk.vehicle
        ev.step(0.0)
        e0 = ev.stats.epoch_monotonic_s
        sensor = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sensor.bind(("127.0.0.2", 0))
        other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        other.bind(("127.0.0.3", 0))
        t0 = 7_000_000_000
        pts = [(2000 + i, 0, 100) if i % 5 else (0, 0, 0) for i in range(96)]  # every 5th: no return
        other.sendto(_livox_packet(t0, 0, pts), ("127.0.0.1", port))
        for k in range(4):
            sensor.sendto(_livox_packet(t0 + 480_000 * k, k, pts), ("127.0.0.1", port))
        sensor.sendto(_livox_packet(t0 + 100_000_000, 0, pts), ("127.0.0.1", port))  # the next frame
        assert eventually(lambda: lk.stats["livox"]["frames"] == 1 and lk.stats["lidar_foreign"] == 1, 2.0), lk.stats
        fb = ev.step(time.monotonic() - e0)
    finally:
        lk.stop()
    lv = lk.stats["livox"]
    assert (lv["accepted"], lv["no_return"], lv["bad_crc"], lv["lost_packets"]) == (5, 5 * 20, 0, 0)
    t_s, points = fb["scan"]
    points, times = np.asarray(points), np.asarray(fb["scan_point_t_s"])
    assert points.shape == (3, 4 * 76)
    i = [j for j in range(96) if j % 5]
    assert np.allclose(points[:, :76].T, [[0.1, (2000 + j) * 1e-3, 0.15] for j in i], atol=1e-9)
    assert np.allclose(np.diff(times[:76]), np.diff(np.array(i) * 5e-6), atol=1e-9)
    assert t_s - times[-1] == pytest.approx(5e-6, abs=1e-9)  # the frame ends at its last slot, a no-return one
    assert np.asarray(fb["scan_origin_B"]) == pytest.approx([0.1, 0.0, 0.05])


def test_attacker_without_key_does_not_change_the_motor_output(sim_vehicle, key_file):
    from dapcf.vehicles import load_vehicle

    v, port, _ = sim_vehicle
    vp = load_vehicle()
    hover = vp.hover_thrust_per_rotor_N()
    with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as lk:
        signer = L.Endpoint(("127.0.0.1", 0), L.load_key(key_file), 42, 191)  # valid packets to mangle
        attacker = L.Endpoint(("127.0.0.1", 0), None, 42, 191)
        forger = L.Endpoint(("127.0.0.1", 0), os.urandom(32), 42, 191)
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            t_end = time.monotonic() + 1.0
            seq = 100
            sent = v.commands_accepted
            while time.monotonic() < t_end:
                lk.send_command_now(np.full(4, hover))
                sent += 1
                for ep in (attacker, forger):
                    seq += 1
                    ep.send(L.encode_rotor_command(ep.mav, seq, [8.0, 0.1, 8.0, 0.1], 8.0, time.monotonic()),
                            ("127.0.0.1", port))
                good = _cmd(signer, 5)
                raw = bytearray(good.pack(signer.mav))
                junk.sendto(bytes(raw[: len(raw) // 2]), ("127.0.0.1", port))  # truncated
                raw[12] ^= 0x55
                junk.sendto(bytes(raw), ("127.0.0.1", port))                     # corrupted
                junk.sendto(os.urandom(40), ("127.0.0.1", port))                  # junk
                assert np.allclose(v.cmd_thrust, hover, atol=1e-5)
                time.sleep(0.004)
            s = v.counters
            assert s["rejected_unsigned"] > 50 and s["rejected_signature"] > 50
            assert s["truncated"] > 50 and s["malformed"] > 50
            assert sent > 50 and eventually(lambda: v.commands_accepted == sent)  # every real one
        finally:
            signer.close()
            attacker.close()
            forger.close()
            junk.close()


def test_vehicle_applies_the_scripts_acceptance_rules(sim_vehicle, key_file):
    """Signed but invalid commands (pymavlink-built, as an independent sender) are rejected by the
    C++ vehicle exactly as dapcf_rotor.lua rejects them; the motor output stays."""
    v, port, _ = sim_vehicle
    ep = L.Endpoint(("127.0.0.1", 0), L.load_key(key_file), 42, 191)
    to = ("127.0.0.1", port)
    mav = ep.mav
    b, c = v.session, 3   # this boot's session, ours

    def raw(group, system, component, *controls):
        return mav.set_actuator_control_target_encode(0, group, system, component, [*controls, 0, b, c])

    try:
        ep.send(L.encode_rotor_command(mav, 10, [2.0] * 4, 8.0, time.monotonic(), session=(b, c)), to)
        assert eventually(lambda: v.commands_accepted == 1)
        bad = [raw(L.CMD_GROUP, 1, 1, float("nan"), 0, 0, 0, 11),
               raw(L.CMD_GROUP, 1, 1, 1.5, 0, 0, 0, 12),
               raw(L.CMD_GROUP, 1, 1, -0.1, 0, 0, 0, 13),
               raw(0, 1, 1, 0.5, 0, 0, 0, 14),                                        # group
               raw(L.CMD_GROUP, 2, 1, 0.5, 0, 0, 0, 15),                              # system
               raw(L.CMD_GROUP, 1, 5, 0.5, 0, 0, 0, 16),                              # component
               raw(L.CMD_GROUP, 1, 1, 0.5, 0, 0, 0, 16.5),                            # seq
               L.encode_rotor_command(mav, 9, [7.0] * 4, 8.0, 0.0, session=(b, c)),   # stale
               L.encode_rotor_command(mav, 10, [7.0] * 4, 8.0, 0.0, session=(b, c)),  # same
               L.encode_rotor_command(mav, 17, [7.0] * 4, 8.0, 0.0, session=(b + 1, c)),  # another boot's
               L.encode_rotor_command(mav, 18, [7.0] * 4, 8.0, 0.0, session=(b, 0))]      # no companion session
        for m in bad:
            ep.send(m, to)
        assert eventually(lambda: v.counters["commands_rejected"] == len(bad))
        assert v.counters["rejected_session"] == 1
        assert v.commands_accepted == 1 and np.allclose(v.cmd_thrust, 2.0, atol=1e-5)
        ep.send(L.encode_rotor_command(mav, 11, [7.0] * 4, 8.0, 0.0, motors_off=True, session=(b, c)), to)
        assert eventually(lambda: v.commands_accepted == 2)
        assert np.allclose(v.cmd_thrust, 0.1)  # motors off: minimum thrust
    finally:
        ep.close()


def test_every_control_slot_is_checked(sim_vehicle, key_file):
    """NaN or an infinity in any of the eight controls is refused; the same command with the slot
    valid is accepted (so each refusal is that slot's)."""
    v, port, _ = sim_vehicle
    ep = L.Endpoint(("127.0.0.1", 0), L.load_key(key_file), 42, 191)
    to = ("127.0.0.1", port)
    try:
        seq = 0
        for i in range(8):
            for bad in (float("nan"), float("inf"), float("-inf")):
                seq += 1
                controls = [0.3, 0.3, 0.3, 0.3, float(seq), 0.0, float(v.session), 4.0]
                controls[i] = bad
                rejected = v.counters["commands_rejected"]
                ep.send(ep.mav.set_actuator_control_target_encode(0, L.CMD_GROUP, 1, 1, controls), to)
                assert eventually(lambda: v.counters["commands_rejected"] == rejected + 1), (i, bad)
        accepted = v.commands_accepted
        ep.send(L.encode_rotor_command(ep.mav, seq + 1, [2.4] * 4, 8.0, 0.0, session=(v.session, 4)), to)
        assert eventually(lambda: v.commands_accepted == accepted + 1)
        assert accepted == 0
    finally:
        ep.close()


class Relay:
    """A man in the middle on loopback: the companion talks to .address; the vehicle's datagrams
    go to the companion, the companion's are recorded (and passed on while forwarding)."""

    def __init__(self, vehicle_port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.companion = None
        self.recorded: list[bytes] = []
        self.forwarding = True
        self._run = True
        self._th = threading.Thread(target=self._loop, daemon=True)
        self._th.start()

    def _loop(self):
        while self._run:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (socket.timeout, OSError):
                continue
            if addr == self.vehicle:
                if self.companion:
                    self.sock.sendto(data, self.companion)
                continue
            self.companion = addr
            self.recorded.append(data)
            if self.forwarding:
                self.sock.sendto(data, self.vehicle)

    def commands(self) -> list[bytes]:
        return [d for d in self.recorded if len(d) > 12 and d[0] == 0xFD and d[7] | d[8] << 8 | d[9] << 16 == 139]

    def close(self):
        self._run = False
        self._th.join(2)
        self.sock.close()


def _command(lk, hover, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        lk.send_command_now(np.full(4, hover))
        time.sleep(0.002)


def test_peer_table_flood_does_not_block_a_signed_companion(key_file):
    """The issue's attack: 1-byte datagrams from more ports than max_peers (8), every 0.05 s,
    before and while the companion connects. Only senders of a signed message are recorded, so
    the companion gets its signed heartbeat, session and odometry, and its commands fly."""
    from dapcf.vehicles import load_vehicle

    gen = _vehicle_in_thread(key_file)
    v, port, _ = next(gen)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(16)]
    flooding = threading.Event()
    flooding.set()

    def flood():
        while flooding.is_set():
            for s_ in socks:
                s_.sendto(b"\x00", ("127.0.0.1", port))
            time.sleep(0.05)

    th = threading.Thread(target=flood, daemon=True)
    th.start()
    try:
        time.sleep(0.6)
        vp = load_vehicle()
        with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as lk:
            _command(lk, vp.hover_thrust_per_rotor_N(), 1.0)
            assert v.mode == "companion"
            assert eventually(lambda: lk.acks == lk.commands_sent) and lk.commands_sent > 50
            assert lk.stats["odometry_rx"] > 20
            assert lk.stats["vehicle_session"] == v.session
        assert v.counters["malformed"] > 100   # the flood arrived
    finally:
        flooding.clear()
        th.join(2)
        for s_ in socks:
            s_.close()
        next(gen, None)


def test_restarted_vehicle_refuses_commands_replayed_from_its_last_boot(key_file, tmp_path):
    """Signed commands recorded by a man in the middle and replayed ~1 s later to the vehicle
    restarted with the same key and boot counter: signatures and MAVLink's one-minute window for
    a new stream pass, the session does not; nothing moves."""
    from dapcf.vehicles import load_vehicle

    vp = load_vehicle()
    state = tmp_path / "vehicle.boot"
    gen = _vehicle_in_thread(key_file, state_file=state)
    v, port, _ = next(gen)
    relay = Relay(port)
    try:
        with L.VehicleLink(f"udp:127.0.0.1:{relay.address[1]}", L.load_key(key_file), vp) as lk:
            assert lk.stats["vehicle_session"] == v.session == 1
            _command(lk, vp.hover_thrust_per_rotor_N(), 0.3)
            assert v.mode == "companion" and v.commands_accepted > 50
    finally:
        relay.close()
        next(gen, None)
    recorded = relay.commands()
    assert len(recorded) > 50
    assert state.read_text().strip() == "1"

    gen = _vehicle_in_thread(key_file, state_file=state)   # the restart
    v2, port2, _ = next(gen)
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert v2.session == 2 and state.read_text().strip() == "2"
        for d in recorded:
            attacker.sendto(d, ("127.0.0.1", port2))
            time.sleep(0.001)
        assert eventually(lambda: v2.counters["rejected_session"] == len(recorded), 2.0)
        c = v2.counters
        assert c["commands_accepted"] == 0 and c["rejected_signature"] == 0 and v2.mode == "hold"
        assert not any("took control" in text for _, text in v2.events)
    finally:
        attacker.close()
        next(gen, None)


def test_restarted_companion_regains_control_after_the_handshake(sim_vehicle, key_file):
    """A restarted companion (a new link: sequence from 1, a new session) waits for the vehicle's
    signed session announcement and takes over with its first command; the old companion's
    recorded stream is refused afterwards (its signing timestamps are older)."""
    from dapcf.vehicles import load_vehicle

    v, port, _ = sim_vehicle
    vp = load_vehicle()
    hover = vp.hover_thrust_per_rotor_N()
    relay = Relay(port)
    try:
        with L.VehicleLink(f"udp:127.0.0.1:{relay.address[1]}", L.load_key(key_file), vp) as first:
            _command(first, hover, 0.2)
            old_session = first.stats["companion_session"]
        assert v.counters["companion_session"] == old_session
    finally:
        relay.close()
    accepted = v.commands_accepted
    with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as second:
        assert second.stats["companion_session"] != old_session
        assert second.send_command_now(np.full(4, hover)) == 1     # its sequence starts again
        _command(second, hover, 0.3)
        assert v.commands_accepted > accepted + 100 and second.acks > 100
        assert v.mode == "companion" and v.counters["companion_session"] == second.stats["companion_session"]
        assert any("took over from" in text for _, text in v.events)
        # The first companion's stream, replayed:
        attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rejected = v.counters["rejected_signature"]
        n = v.commands_accepted
        for d in relay.commands():
            attacker.sendto(d, ("127.0.0.1", port))
        attacker.close()
        assert eventually(lambda: v.counters["rejected_signature"] >= rejected + len(relay.commands()))
        assert v.commands_accepted == n


@pytest.fixture
def stock_vehicle(key_file):
    """dapcf.vehicle --firmware stock in a thread of this process."""
    yield from _vehicle_in_thread(key_file, firmware="stock")


def test_stock_vehicle_reads_pymavlink_attitude_targets(stock_vehicle, key_file):
    """Stock firmware: signed SET_ATTITUDE_TARGET built by pymavlink (independent of the C++
    companion) with body rates FRD is read as FLU; invalid ones are rejected, unsigned and
    wrongly signed ones dropped, rotor commands ignored (counted)."""
    v, port, _ = stock_vehicle
    key = L.load_key(key_file)
    ep = L.Endpoint(("127.0.0.1", 0), key, 42, 191)
    nokey = L.Endpoint(("127.0.0.1", 0), None, 42, 191)
    forger = L.Endpoint(("127.0.0.1", 0), os.urandom(32), 42, 191)
    to = ("127.0.0.1", port)
    q = [1.0, 0.0, 0.0, 0.0]
    try:
        ep.send(ep.mav.set_attitude_target_encode(0, 1, 1, 128, q, 0.2, 0.3, -0.4, 0.35), to)
        assert eventually(lambda: v.commands_accepted == 1)
        assert v.mode == "companion"
        assert np.allclose(v.attitude_target, [0.35, 0.2, -0.3, 0.4], atol=1e-6)  # FRD → FLU
        bad = [ep.mav.set_attitude_target_encode(0, 1, 1, 0, q, 1.0, 0.0, 0.0, 0.5),             # attitude used
               ep.mav.set_attitude_target_encode(0, 1, 1, 128 | 7, q, 1.0, 0.0, 0.0, 0.5),       # rates ignored
               ep.mav.set_attitude_target_encode(0, 1, 1, 128 | 64, q, 1.0, 0.0, 0.0, 0.5),      # thrust ignored
               ep.mav.set_attitude_target_encode(0, 2, 1, 128, q, 1.0, 0.0, 0.0, 0.5),           # system
               ep.mav.set_attitude_target_encode(0, 1, 5, 128, q, 1.0, 0.0, 0.0, 0.5),           # component
               ep.mav.set_attitude_target_encode(0, 1, 1, 128, q, 1.0, 0.0, 0.0, 1.5),           # thrust > 1
               ep.mav.set_attitude_target_encode(0, 1, 1, 128, q, float("nan"), 0.0, 0.0, 0.5)]  # NaN
        for m in bad:
            ep.send(m, to)
        assert eventually(lambda: v.counters["commands_rejected"] == len(bad))
        for e in (nokey, forger):
            e.send(e.mav.set_attitude_target_encode(0, 1, 1, 128, q, 3.0, 0.0, 0.0, 1.0), to)
        ep.send(L.encode_rotor_command(ep.mav, 5, [8.0, 0.1, 8.0, 0.1], 8.0, time.monotonic()), to)
        assert eventually(lambda: v.counters["rejected_unsigned"] >= 1 and v.counters["rejected_signature"] >= 1
                          and v.counters["commands_ignored"] == 1)
        assert v.commands_accepted == 1
        assert np.allclose(v.attitude_target, [0.35, 0.2, -0.3, 0.4], atol=1e-6)
    finally:
        for e in (ep, nokey, forger):
            e.close()


def test_cli_firmware_and_link_mode_options():
    env = dict(os.environ)
    for cmd in (["dapcf.vehicle", "--firmware", "px4"], ["dapcf.fly", "--connect", "udp:127.0.0.1:1", "--link-mode", "rpm"]):
        r = subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True, env=env, timeout=60)
        assert r.returncode == 2 and "invalid choice" in r.stderr, r.stderr
    from dapcf.fly import parse_args

    assert parse_args(["--connect", "udp:127.0.0.1:1"])[1].link_mode == "rotor"
    assert parse_args(["--connect", "udp:127.0.0.1:1", "--link-mode", "attitude"])[1].link_mode == "attitude"


def test_cli_lidar_input_options(key_file):
    """Bad LiDAR options: one line naming the option or field, exit status 2."""
    env = dict(os.environ)
    for cmd, what in ((["dapcf.vehicle", "--lidar-format", "livox-sdk2", "--lidar-model", "spinning16", "--key",
                        str(key_file), "--listen", f"udp:127.0.0.1:{free_port()}"], "lidar_format"),
                      (["dapcf.vehicle", "--lidar-decimation", "0", "--key", str(key_file)], "--lidar-decimation"),
                      (["dapcf.fly", "--tunnel", "straight", "--connect", f"udp:127.0.0.1:{free_port()}", "--key",
                        str(key_file), "--lidar-input", "livox-sdk2", "--lidar-listen", "192.168.1.50"], "lidar_listen"),
                      (["dapcf.fly", "--tunnel", "straight", "--connect", f"udp:127.0.0.1:{free_port()}", "--key",
                        str(key_file), "--lidar-input", "livox-sdk2", "--lidar-source", "sensor"], "lidar_source_host")):
        r = subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True, env=env, timeout=60)
        assert r.returncode == 2 and what in r.stderr and len(r.stderr.strip().splitlines()) == 1, (cmd, r.stderr)
    from dapcf.fly import parse_args

    cfg = parse_args(["--connect", "udp:127.0.0.1:1", "--lidar-input", "livox-sdk2", "--lidar-listen",
                      "192.168.1.50:56301"])[1]
    assert (cfg.lidar_input, cfg.lidar_listen) == ("livox-sdk2", "192.168.1.50:56301")
    core = L.LinkParams(lidar_input="livox-sdk2", lidar_listen="192.168.1.50:56301",
                        lidar_mount_rpy_deg=(0.0, 0.0, 90.0)).to_core(("127.0.0.1", 14560))
    assert (core.lidar_host, core.lidar_port) == ("192.168.1.50", 56301)
    assert np.allclose(core.livox.mount_rpy_deg, [0.0, 0.0, 90.0])


def eventually(cond, timeout_s: float = 1.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.002)
    return cond()


def test_vehicle_failsafe_on_command_silence_and_recovery(sim_vehicle, key_file):
    from dapcf.vehicles import load_vehicle

    v, port, _ = sim_vehicle
    vp = load_vehicle()
    hover = vp.hover_thrust_per_rotor_N()
    with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as lk:
        for _ in range(100):
            lk.send_command_now(np.full(4, hover))
            time.sleep(0.002)
        assert v.mode == "companion"
        t_stop = v.boot_s()
        time.sleep(0.3)
        assert v.mode == "failsafe_land"
        ev = [(t, s) for t, s in v.events if "command timeout" in s]
        # 50 ms timeout, detected within the vehicle loop's scheduling slack on a loaded machine.
        assert ev and t_stop - 0.02 + 0.05 <= ev[-1][0] <= t_stop + 0.05 + 0.06
        z0 = v.state.p_W[2]
        time.sleep(1.0)
        assert v.state.p_W[2] < z0 - 0.05  # its own descent
        for _ in range(20):
            lk.send_command_now(np.full(4, hover))
            time.sleep(0.002)
        assert v.mode == "companion"
        assert any("commands back" in s for _, s in v.events)


def test_companion_sees_telemetry_loss_and_its_return(sim_vehicle, key_file):
    """Telemetry silence (> 50 ms) is logged as link lost; the ExternalVehicle delivers nothing
    new, so the FlightSystem's stream watchdogs see the stale stamps."""
    from dapcf.vehicles import load_vehicle

    v, port, _ = sim_vehicle
    vp = load_vehicle()
    with L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_file), vp) as lk:
        ev = lk.vehicle
        time.sleep(0.3)
        ev.step(0.0)
        e0 = ev.stats.epoch_monotonic_s
        # Cut the vehicle's sending for 200 ms.
        v.set_transmit_enabled(False)
        t_cut = time.monotonic()
        time.sleep(0.2)
        fb = ev.step(time.monotonic() - e0)
        fb = ev.step(time.monotonic() - e0)
        assert fb["imu"] is None and fb["odometry"] is None
        v.set_transmit_enabled(True)
        time.sleep(0.2)
        _recs, events = lk.drain_stats()
        lost = [t for t, s in events if "lost" in s]
        back = [t for t, s in events if "back" in s]
        assert lost and back
        assert lost[0] - t_cut < 0.05 + 0.03
        fb = ev.step(time.monotonic() - e0)
        assert fb["imu"] is not None


# --- MAVProxy, a ground station we did not write ---------------------------------------------------

def test_mavproxy_sees_heartbeat_and_attitude(tmp_path):
    """MAVProxy with the key (its signing module, the passphrase → SHA-256 key both sides derive)
    is answered: only a sender of a signed message becomes a telemetry peer."""
    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
    if not Path(exe).exists():
        pytest.skip("MAVProxy not installed (pip install MAVProxy)")
    passphrase = "dapcf-mavproxy-test"  # one word: MAVProxy takes the first argument
    key_file = tmp_path / "passphrase.key"
    key_file.write_text(passphrase + "\n")
    gen = _vehicle_in_thread(key_file)
    v, port, _ = next(gen)
    proc = subprocess.Popen([sys.executable, exe, f"--master=udpout:127.0.0.1:{port}", "--daemon", "--non-interactive",
                             f"--state-basedir={tmp_path}", "--logfile=mav.tlog", "--default-modules=", "--nowait",
                             "--cmd", f"module load signing; signing key {passphrase}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=tmp_path)
    try:
        time.sleep(6.0)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        next(gen, None)
    logs = list(tmp_path.rglob("mav.tlog"))
    assert logs, proc.stdout.read().decode(errors="replace")[-2000:]
    from pymavlink import mavutil

    seen = set()
    mlog = mavutil.mavlink_connection(str(logs[0]))
    while True:
        m = mlog.recv_match(blocking=False)
        if m is None:
            break
        if m.get_srcSystem() == L.VEHICLE_SYSID:
            seen.add(m.get_type())
    assert "HEARTBEAT" in seen and "ATTITUDE" in seen, seen
    assert v.counters["rejected_unsigned"] > 0 or v.commands_accepted == 0  # MAVProxy cannot command


# --- end to end (real time, ~18 s) ------------------------------------------------------------------

def _realtime_scheduling_permitted() -> bool:
    """Whether SCHED_FIFO is allowed here (checked in a child, not to change this process)."""
    code = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def _tunnel_flight_over_link(key_file, tmp_path, firmware: str, link_mode: str, vehicle_args=(), fly_args=(),
                             check_log=None) -> list:
    """One real-time straight-tunnel flight over the signed link; the list of what went wrong
    (check_log(log_path) adds its own)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    port = free_port()
    env = dict(os.environ)
    veh = subprocess.Popen([sys.executable, "-m", "dapcf.vehicle", "--listen", f"udp:127.0.0.1:{port}", "--key",
                            str(key_file), "--tunnel", "straight", "--duration", "55", "--json", "--firmware", firmware,
                            *vehicle_args],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    try:
        time.sleep(1.5)
        log = tmp_path / "flight.mcap"
        fly = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--connect",
                              f"udp:127.0.0.1:{port}", "--key", str(key_file), "--json", "--link-mode", link_mode,
                              "--log", str(log), *fly_args], capture_output=True, text=True, env=env, timeout=58)
    finally:
        veh.terminate()
        vout, _ = veh.communicate(timeout=10)
    summary = json.loads(fly.stdout.strip().splitlines()[-1])
    record = json.loads(vout.strip().splitlines()[-1])
    from dapcf.flightlog import read_topics

    problems = []
    if not read_topics(log).get("/link/stats", 0) > 5:
        problems.append("no link statistics in the log")
    if not (record["commands_accepted"] > 1000 and record["commands_ignored"] == 0):
        problems.append(f"commands accepted {record['commands_accepted']}, ignored {record['commands_ignored']}")
    if record["firmware"] != firmware:
        problems.append(f"vehicle firmware {record['firmware']}")
    if not summary["success"]:
        problems.append(f"flight failed: {summary.get('reason')} {record['events']} {fly.stderr[-1500:]}")
    if record["collided"]:
        problems.append("the vehicle collided")
    if not (summary["duration_s"] is not None and 4.0 < summary["duration_s"] < 15.0):  # through the tunnel
        problems.append(f"tunnel duration {summary['duration_s']}")
    # The vehicle's own failsafe acted only after the companion had finished (landed, exited).
    timeouts = [t for t, s in record["events"] if "command timeout" in s]
    if len(timeouts) > 1:
        problems.append(f"vehicle failsafe during the flight: {record['events']}")
    if check_log is not None:
        problems += check_log(log, record)
    return problems


# Real-time flights over the link: their 50 ms watchdogs need SCHED_FIFO for the link and loop
# threads on a loaded machine. A stall of this shared VM longer than that ends a flight in a
# failsafe by design (docs/link.md), so a flight that fails is flown once more.
realtime_link_flight = pytest.mark.skipif(
    os.environ.get("DAPCF_LINK_E2E") != "1" and not _realtime_scheduling_permitted(),
    reason="real-time flight whose 50 ms link watchdogs need SCHED_FIFO for the link and loop "
           "threads on a loaded machine (not permitted here); force with DAPCF_LINK_E2E=1")


def _passes_once_in_two(fly_once, what: str) -> None:
    """fly_once(i) returns what went wrong in attempt i; one of two attempts must pass."""
    attempts = []
    for i in range(2):
        problems = fly_once(i)
        if not problems:
            return
        attempts.append(problems)
    pytest.fail(f"both {what} failed: {attempts}")


@realtime_link_flight
@pytest.mark.parametrize("firmware,link_mode", [("lua", "rotor"), ("stock", "attitude")])
def test_end_to_end_tunnel_flight_over_mavlink(key_file, tmp_path, firmware, link_mode):
    """REAL TIME: dapcf.vehicle (subprocess) + dapcf.fly --connect, signed, straight tunnel; with
    the Lua script's rotor commands, and with stock firmware's rate loop (SET_ATTITUDE_TARGET).
    A stall of this shared VM longer than the 50 ms link watchdogs ends a flight in a failsafe by
    design (docs/link.md, about one flight in 30 here), so a failed flight is flown once more;
    one of the two must pass every check."""
    _passes_once_in_two(lambda i: _tunnel_flight_over_link(key_file, tmp_path / f"attempt{i}", firmware, link_mode),
                        "flights")


def _last_livox_counters(log):
    """The companion's Livox SDK2 counters in the flight log's last link record (None: none)."""
    from dapcf.flightlog import read_log

    contents = read_log(log)
    stats = [json.loads(m.data) for m in contents.messages if contents.topic(m) == "/link/stats"]
    return stats[-1].get("livox") if stats else None


def _livox_frames_checked(log, record) -> list:
    """What the companion's Livox SDK2 parser saw, from the flight log's last link record."""
    lv = _last_livox_counters(log)
    if lv is None:
        return ["no Livox counters in the link records"]
    problems = []
    # 10 Hz frames of 2000 points in 21 packets over a flight of ≥ 4 s
    if not (lv["frames"] >= 40 and lv["accepted"] >= 20 * lv["frames"]):
        problems.append(f"Livox frames {lv}")
    if lv["bad_crc"] or lv["bad_length"] or lv["truncated"] or lv["bad_header"] or lv["out_of_order"]:
        problems.append(f"Livox packets refused: {lv}")
    if not record["lidar_packets_sent"] >= lv["accepted"]:
        problems.append(f"vehicle sent {record['lidar_packets_sent']} packets, companion accepted {lv['accepted']}")
    return problems


# The emulated Mid-360 of the SDK2 flight: every 10th point (2000 per 10 Hz frame), pitched 20°
# down so that its −7°…+52° field of view sees the floor ahead, range noise 1 cm (the 16-line
# preset's) instead of the datasheet's 2-3 cm: with those the flight system's map, not the link,
# closes the 0.6 m tunnel or grazes a wall in lockstep as well (docs/link.md, "LiDAR input").
LIVOX_FLIGHT_LIDAR = {"model": "mid360", "mount_rpy_deg": [0, 20, 0],
                      "mid360": {"decimation": 10, "range_noise_near_m": 0.01, "range_noise_far_m": 0.01}}
# With beams without a return dropped, the tube ahead is carved only by the returns: at every
# 10th point the passage ahead stayed narrower than the planner needs for longer than the
# no-passage timeout in 2 of 4 flights (refused mid-tunnel); at every 5th point (4000 per frame,
# a fifth of the real sensor's) 4 of 4 flew (docs/link.md, "Flown").
LIVOX_FLIGHT_LIDAR_NO_RETURN_DROPPED = {**LIVOX_FLIGHT_LIDAR,
                                        "mid360": {**LIVOX_FLIGHT_LIDAR["mid360"], "decimation": 5}}


@realtime_link_flight
@pytest.mark.parametrize("no_return", ["zero", "max-range"])
def test_end_to_end_tunnel_flight_with_the_lidar_as_livox_sdk2_packets(key_file, tmp_path, no_return):
    """REAL TIME (~20 s each): the straight tunnel over the signed link (Lua script) with the
    LiDAR an emulated Livox Mid-360 (LIVOX_FLIGHT_LIDAR, LIVOX_FLIGHT_LIDAR_NO_RETURN_DROPPED for
    `zero`): the vehicle sends its simulated frames
    as SDK2 point packets, the companion parses them in C++ into frames with per-point times
    (`--lidar-input livox-sdk2`, the mount from the mission's params.sim.lidar) and maps the
    tunnel from them. `zero`: beams without a return go out as (0, 0, 0), as a real Mid-360
    sends them; they carry no direction and are dropped, so the open air at and beyond the exit
    is known free only from the mission's declared goal area (goal_free_half_width_m,
    exit_free_length_m; docs/planning.md). `max-range`: the emulator's `--livox-no-return
    max-range`, points at max range in their direction, which a real sensor cannot send. The
    flight must pass every check of the datagram flight, and no packet may be refused. As
    there, a failed flight (a VM stall tripping a watchdog) is flown once more."""
    import yaml

    tmp_path.mkdir(parents=True, exist_ok=True)
    sim_file, mission = tmp_path / "sim.yaml", tmp_path / "mission.yaml"
    lidar = LIVOX_FLIGHT_LIDAR_NO_RETURN_DROPPED if no_return == "zero" else LIVOX_FLIGHT_LIDAR
    sim_file.write_text(yaml.safe_dump({"lidar": lidar}))
    params = {"sim": {"lidar": lidar}}
    if no_return == "zero":  # the operator declares the exit end and the goal area clear
        params["mission"] = {"goal_free_half_width_m": 0.4, "exit_free_length_m": 0.5}
    mission.write_text(yaml.safe_dump({"params": params}))
    vehicle = ("--lidar-format", "livox-sdk2", "--sim-params", str(sim_file))
    if no_return == "max-range":
        vehicle += ("--livox-no-return", "max-range")
    fly = ("--lidar-input", "livox-sdk2", "--mission", str(mission))

    def check_log(log, record):
        problems = _livox_frames_checked(log, record)
        lv = _last_livox_counters(log)
        # (0, 0, 0) points arrived and were dropped: beams out of the tunnel's ends and the
        # blind zone; at max range only the blind zone's slots are zero.
        points_per_frame = 20000 // lidar["mid360"]["decimation"]
        if no_return == "zero" and lv and not lv["no_return"] > 0.05 * points_per_frame * lv["frames"]:
            problems.append(f"few (0, 0, 0) points: {lv}")
        return problems

    _passes_once_in_two(lambda i: _tunnel_flight_over_link(key_file, tmp_path / f"attempt{i}", "lua", "rotor",
                                                           vehicle_args=vehicle, fly_args=fly,
                                                           check_log=check_log), "flights")


def _hover_over_link(key_file, firmware: str, link_mode: str) -> list:
    """One real-time 6 s hover in the open scene over the link; the list of what went wrong."""
    from dapcf._core import PolynomialTrajectory
    from dapcf.experiments.trajectories import hold_piece
    from dapcf.fly import FlightConfig, run_flight
    from dapcf.vehicle import MavlinkVehicle

    port = free_port()
    hold_s = 6.0
    v = MavlinkVehicle(f"udp:127.0.0.1:{port}", L.load_key(key_file), scene="open", seed=3, firmware=firmware)
    th = threading.Thread(target=lambda: v.run(hold_s + 20.0), daemon=True)
    th.start()
    p0 = np.asarray(v.initial.p_W, dtype=float)
    samples: list = []
    done = threading.Event()

    def sample():
        while not done.is_set():
            samples.append((time.monotonic(), v.mode, np.asarray(v.state.p_W, dtype=float)))
            time.sleep(0.01)

    sp = threading.Thread(target=sample, daemon=True)
    sp.start()
    try:
        cfg = FlightConfig(tunnel="straight", connect=f"udp:127.0.0.1:{port}", key=str(key_file), link_mode=link_mode,
                           seed=3, params={"mission": {"initial_free_half_width_m": 0.0}, "sim": {"lidar_enabled": False}})
        res = run_flight(cfg, world=v.world, trajectory=PolynomialTrajectory([hold_piece(p0, hold_s)], v.yaw, 0.0),
                         write_log=False)
    finally:
        done.set()
        sp.join(2)
        v.stop()
        th.join(5)
    if res.summary["reason"] != "trajectory complete":
        return [f"flight ended: {res.summary}"]
    problems = []
    t_take = next((t for t, m, _ in samples if m == "companion"), None)
    if t_take is None:
        return ["the companion never took over"]
    err = np.array([np.linalg.norm(p - p0) for t, m, p in samples if m == "companion" and t > t_take + 2.0])
    if not len(err) > 200:
        problems.append(f"{len(err)} samples under the companion's control")
    else:
        print(f"{firmware}/{link_mode}: hover error mean {err.mean():.4f} m, max {err.max():.4f} m")
        if not (err.mean() < 0.03 and err.max() < 0.08):
            problems.append(f"hover error mean {err.mean():.4f} m, max {err.max():.4f} m")
    if not (v.counters["commands_ignored"] == 0 and v.commands_accepted > 1000):
        problems.append(f"commands ignored {v.counters['commands_ignored']}, accepted {v.commands_accepted}")
    return problems


@realtime_link_flight
@pytest.mark.parametrize("firmware,link_mode", [("stock", "attitude"), ("lua", "rotor")])
def test_hover_over_mavlink_in_open_space(key_file, firmware, link_mode):
    """REAL TIME (~9 s): the full system holds a 6 s hover in the open scene through the link,
    the stock firmware's rate loop (SET_ATTITUDE_TARGET) or the Lua script's rotor commands.
    Error from the vehicle's truth after 2 s under the companion's control. A wrong frame or
    thrust mapping in the fallback tips or drops the vehicle within the first second. As with the
    tunnel flight, a failed hover (a VM stall tripping a watchdog) is flown once more."""
    _passes_once_in_two(lambda _: _hover_over_link(key_file, firmware, link_mode), "hovers")
