"""The vehicle link (issue 9): MAVLink 2 between the companion computer and the flight controller.

Protocol (what ``firmware/ardupilot/dapcf_rotor.lua`` consumes and ``python -m dapcf.vehicle``
speaks):

* **Rotor command, companion → FC, 200–500 Hz.** ``SET_ACTUATOR_CONTROL_TARGET`` (#139, common
  set, in every ArduPilot parser, and not handled by stock Copter, so it reaches the Lua script
  through ``mavlink:register_rx_msgid`` and nothing else acts on it): ``group_mlx = 4``
  (:data:`CMD_GROUP`), ``target_system/component`` the FC, ``time_usec`` the companion's monotonic
  clock, ``controls[0..3]`` rotor thrust as a fraction of the maximum rotor thrust (0..1) in
  DESIGN §2 rotor order (= ArduPilot quad-X motors 1..4), ``controls[4]`` a 24-bit sequence
  number (exact in a float), ``controls[5]`` 1 to stop the motors, ``controls[6..7]`` 0.
  One message carries all four rotors; a NAMED_VALUE_FLOAT series would take four messages and
  could tear between rotors.
* **Acknowledgement, FC → companion.** ``NAMED_VALUE_FLOAT`` name ``DPC_SEQ`` with the sequence
  of an accepted command (``gcs:send_named_float`` in Lua): command round trip and loss.
* **Fallback for stock firmware.** ``SET_ATTITUDE_TARGET`` body rates + normalised thrust in
  GUIDED_NOGPS (:func:`attitude_target_from_rotor_command`); the FC's rate loop replaces INDI.
* **Telemetry, FC → companion.** ``HIGHRES_IMU`` (FRD), ``ESC_TELEMETRY_1_TO_4`` (rpm),
  ``ATTITUDE_QUATERNION`` + ``LOCAL_POSITION_NED`` with one ``time_boot_ms`` (paired into one
  odometry sample), ``HEARTBEAT``, ``TIMESYNC`` replies. External odometry out: ``ODOMETRY``.
* **LiDAR.** Not a flight-controller stream: the sensor talks to the companion directly (a
  Livox sends UDP). The simulated vehicle sends its scans as :func:`pack_scan` datagrams on the
  MAVLink port + 1, authenticated with an HMAC-SHA256 tag under the same key.

Security: MAVLink 2 signing on by default with a 32-byte key from a file (:func:`load_key`).
Signatures are checked before the replay timestamp is accepted (pymavlink records the timestamp
first, so one forged packet with a far-future timestamp would lock the real sender out).

Frames: ArduPilot is NED / FRD; DAPCF is ENU (world z up) / FLU (body x forward, y left, z up),
quaternions [w, x, y, z] body → world. :func:`enu_to_ned`, :func:`flu_to_frd` and
:func:`quat_flu_enu_to_frd_ned` convert (each its own inverse).
"""
from __future__ import annotations

import hashlib
import hmac
import math
import os
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

CMD_GROUP = 4
ACK_NAME = "DPC_SEQ"
SEQ_MOD = 1 << 24
VEHICLE_SYSID, VEHICLE_COMPID = 1, 1
COMPANION_SYSID, COMPANION_COMPID = 42, 191   # 191: MAV_COMP_ID_ONBOARD_COMPUTER
SIGNING_EPOCH = 1420070400.0                   # 2015-01-01, MAVLink signing timestamps (10 µs)
COPTER_MODE_GUIDED_NOGPS, COPTER_MODE_LAND, COPTER_MODE_GUIDED = 20, 9, 4

# ---------------------------------------------------------------------------------------------
# Frames


def enu_to_ned(v) -> np.ndarray:
    """World vector ENU → NED (and back: the map is its own inverse)."""
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def flu_to_frd(v) -> np.ndarray:
    """Body vector FLU → FRD (and back)."""
    v = np.asarray(v, dtype=float)
    return np.array([v[0], -v[1], -v[2]])


ned_to_enu = enu_to_ned
frd_to_flu = flu_to_frd


def quat_mul(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


_Q_NED_ENU = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])  # π about (x+y)/√2
_Q_FLU_FRD = np.array([0.0, 1.0, 0.0, 0.0])                           # π about x


def quat_flu_enu_to_frd_ned(q_wxyz) -> np.ndarray:
    """Attitude body(FLU)→world(ENU) → body(FRD)→world(NED), [w, x, y, z], w ≥ 0 (and back)."""
    q = quat_mul(quat_mul(_Q_NED_ENU, np.asarray(q_wxyz, dtype=float)), _Q_FLU_FRD)
    return -q if q[0] < 0 else q


quat_frd_ned_to_flu_enu = quat_flu_enu_to_frd_ned


def euler_zyx(q_wxyz) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a [w, x, y, z] quaternion (for the ATTITUDE message)."""
    w, x, y, z = q_wxyz
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


# ---------------------------------------------------------------------------------------------
# Keys and signing


def load_key(path: os.PathLike | str) -> bytes:
    """A signing key file: 64 hex digits, 32 raw bytes, or a passphrase (SHA-256 of its text,
    as MAVProxy's ``signing setup`` derives it)."""
    data = Path(path).read_bytes()
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return data
    if not text:
        raise ValueError(f"{path}: empty signing key file")
    return hashlib.sha256(text).digest()


def write_key(path: os.PathLike | str, key: Optional[bytes] = None) -> bytes:
    """Writes a new random key (hex) readable by the owner only; returns it."""
    key = key or os.urandom(32)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key


class _MAVLink(mavlink.MAVLink):
    """pymavlink's parser with the signature checked before the replay timestamp is stored."""

    def check_signature(self, msgbuf, srcSystem, srcComponent):  # noqa: N802 (pymavlink API)
        h = hashlib.sha256()
        h.update(self.signing.secret_key)
        h.update(msgbuf[:-6])
        if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
            return False
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        key = (msgbuf[-13], srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(key)
        if last is not None and timestamp <= last:
            return False
        if last is None and timestamp + 6000 * 1000 < self.signing.timestamp:
            return False
        self.signing.stream_timestamps[key] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True


def signing_timestamp_now() -> int:
    return int((time.time() - SIGNING_EPOCH) * 1e5)


# ---------------------------------------------------------------------------------------------
# One UDP endpoint: framing, decoding, counters


@dataclass
class EndpointStats:
    rx_packets: int = 0
    rx_datagrams: int = 0
    rx_by_type: dict = field(default_factory=dict)
    malformed: int = 0        # bad magic, length, CRC or payload
    truncated: int = 0        # datagram ends inside a packet
    rejected_signature: int = 0
    rejected_unsigned: int = 0
    unknown: int = 0          # message id not in the dialect
    tx_packets: int = 0
    tx_errors: int = 0


def parse_address(url: str) -> tuple[str, int]:
    """``udp:127.0.0.1:PORT`` (or ``udpin:``/``udpout:``) → (host, port); loopback only."""
    scheme, _, rest = url.partition(":")
    if scheme not in ("udp", "udpin", "udpout") or ":" not in rest:
        raise ValueError(f"{url!r}: expected udp:127.0.0.1:PORT")
    host, _, port = rest.rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        raise ValueError(f"{url!r}: port must be an integer") from None
    if not 0 <= port_n < 65536:
        raise ValueError(f"{url!r}: port out of range")
    if host in ("localhost",):
        host = "127.0.0.1"
    if not host.startswith("127."):
        raise ValueError(f"{url!r}: the link is loopback only (127.0.0.0/8)")
    return host, port_n


class Endpoint:
    """A MAVLink 2 UDP endpoint with signing. Each datagram is framed here, packet by packet,
    so a truncated or corrupt datagram is counted and dropped without desynchronising the next."""

    def __init__(self, bind: tuple[str, int], key: Optional[bytes], src_system: int, src_component: int,
                 allow_unsigned: bool = False, allow_unsigned_ids: tuple[int, ...] = ()):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(bind)
        self.address = self.sock.getsockname()
        self.mav = _MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = False
        self.stats = EndpointStats()
        self._tx_lock = threading.Lock()
        self.signed = key is not None
        if key is not None:
            if len(key) != 32:
                raise ValueError("signing key must be 32 bytes")
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = signing_timestamp_now()
            ids = set(allow_unsigned_ids)
            self.mav.signing.allow_unsigned_callback = (
                (lambda _m, _id: True) if allow_unsigned else (lambda _m, msg_id: msg_id in ids))

    def close(self) -> None:
        self.sock.close()

    def send(self, msg, addr) -> None:
        with self._tx_lock:
            try:
                buf = msg.pack(self.mav)
                self.mav.seq = (self.mav.seq + 1) % 256
                self.sock.sendto(buf, addr)
                self.stats.tx_packets += 1
            except OSError:
                self.stats.tx_errors += 1

    def decode_datagram(self, data: bytes) -> list:
        """Every valid, accepted message of one datagram; the rest is counted."""
        st = self.stats
        st.rx_datagrams += 1
        out = []
        i, n = 0, len(data)
        while i < n:
            magic = data[i]
            if magic == 0xFD:
                if n - i < 10:
                    st.truncated += 1
                    break
                length = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
            elif magic == 0xFE:
                if n - i < 6:
                    st.truncated += 1
                    break
                length = 8 + data[i + 1]
            else:
                st.malformed += 1
                break  # no resynchronisation inside a datagram: drop the rest
            if n - i < length:
                st.truncated += 1
                break
            pkt = bytearray(data[i:i + length])
            i += length
            try:
                m = self.mav.decode(pkt)
            except mavlink.MAVError as e:
                text = str(e)
                if "signature" in text.lower():
                    if pkt[0] == 0xFD and pkt[2] & 0x01:
                        st.rejected_signature += 1
                    else:
                        st.rejected_unsigned += 1
                else:
                    st.malformed += 1
                continue
            except Exception:  # a payload pymavlink cannot unpack
                st.malformed += 1
                continue
            if isinstance(m, mavlink.MAVLink_unknown):
                st.unknown += 1
                continue
            st.rx_packets += 1
            t = m.get_type()
            st.rx_by_type[t] = st.rx_by_type.get(t, 0) + 1
            out.append(m)
        return out

    def receive(self, timeout_s: Optional[float]) -> list[tuple[object, tuple]]:
        """Blocks up to timeout_s for one datagram (None: non-blocking); returns (msg, addr)."""
        self.sock.settimeout(timeout_s)
        try:
            data, addr = self.sock.recvfrom(65536)
        except (socket.timeout, BlockingIOError):
            return []
        except OSError:
            return []
        return [(m, addr) for m in self.decode_datagram(data)]


# ---------------------------------------------------------------------------------------------
# Rotor command message


def encode_rotor_command(mav, seq: int, thrust_N, thrust_max_N: float, t_mono_s: float,
                         motors_off: bool = False, target=(VEHICLE_SYSID, VEHICLE_COMPID)):
    frac = np.clip(np.asarray(thrust_N, dtype=float) / thrust_max_N, 0.0, 1.0)
    controls = [float(frac[0]), float(frac[1]), float(frac[2]), float(frac[3]), float(seq % SEQ_MOD),
                1.0 if motors_off else 0.0, 0.0, 0.0]
    return mav.set_actuator_control_target_encode(int(t_mono_s * 1e6), CMD_GROUP, target[0], target[1], controls)


@dataclass
class RotorCommandMsg:
    seq: int
    thrust_frac: np.ndarray
    motors_off: bool
    time_usec: int


def decode_rotor_command(msg, system: int = VEHICLE_SYSID, component: int = VEHICLE_COMPID) -> Optional[RotorCommandMsg]:
    """The script's acceptance rules: our group, addressed to us, finite fractions in [0, 1],
    an integral sequence number. None if any fails."""
    if msg.get_type() != "SET_ACTUATOR_CONTROL_TARGET" or msg.group_mlx != CMD_GROUP:
        return None
    if msg.target_system != system or msg.target_component not in (component, 0):
        return None
    c = np.asarray(msg.controls, dtype=float)
    if not np.all(np.isfinite(c)) or np.any(c[:4] < 0.0) or np.any(c[:4] > 1.0):
        return None
    if c[4] < 0 or c[4] >= SEQ_MOD or c[4] != math.floor(c[4]):
        return None
    return RotorCommandMsg(int(c[4]), c[:4].copy(), bool(c[5] >= 0.5), int(msg.time_usec))


def attitude_target_from_rotor_command(thrust_N, w_B, vehicle, rate_time_constant_s: float = 0.05):
    """Fallback mode (stock firmware): the rotor command as body rates + normalised thrust for
    SET_ATTITUDE_TARGET. The torque τ = M_t·T of the command, integrated over the FC rate loop's
    time constant, is the rate the FC should reach: ω_sp = ω + J⁻¹(τ − ω × Jω)·τ_rc (FLU → FRD
    for the message). Thrust: ΣT / (4 T_max)."""
    from ._core import Allocation

    T = np.asarray(thrust_N, dtype=float)
    wrench = np.asarray(Allocation(vehicle).matrix) @ T
    J = np.diag(np.asarray(vehicle.inertia_kg_m2, dtype=float).ravel()[:3]) if np.ndim(vehicle.inertia_kg_m2) == 1 \
        else np.asarray(vehicle.inertia_kg_m2, dtype=float)
    w = np.asarray(w_B, dtype=float)
    w_dot = np.linalg.solve(J, wrench[1:] - np.cross(w, J @ w))
    w_sp = flu_to_frd(w + w_dot * rate_time_constant_s)
    thrust = float(np.clip(T.sum() / (4.0 * vehicle.rotor_thrust_max_N), 0.0, 1.0))
    return w_sp, thrust


def encode_attitude_target(mav, t_boot_ms: int, w_sp_frd, thrust01: float, target=(VEHICLE_SYSID, VEHICLE_COMPID)):
    # type_mask bit 7 (128): ignore attitude; body rates and thrust used.
    return mav.set_attitude_target_encode(t_boot_ms, target[0], target[1], 128, [1.0, 0.0, 0.0, 0.0],
                                          float(w_sp_frd[0]), float(w_sp_frd[1]), float(w_sp_frd[2]), thrust01)


# ---------------------------------------------------------------------------------------------
# LiDAR datagrams (vehicle → companion, port + 1)

_SCAN_HEADER = struct.Struct("<4sIdI")  # magic, sequence, stamp (vehicle boot s), point count
_SCAN_MAGIC = b"DPCL"
_TAG = 16


def pack_scan(key: Optional[bytes], seq: int, t_boot_s: float, points_B: np.ndarray) -> bytes:
    pts = np.ascontiguousarray(np.asarray(points_B, dtype=np.float32).reshape(-1, 3))
    body = _SCAN_HEADER.pack(_SCAN_MAGIC, seq & 0xFFFFFFFF, t_boot_s, len(pts)) + pts.tobytes()
    tag = hmac.new(key, body, hashlib.sha256).digest()[:_TAG] if key else b"\0" * _TAG
    return body + tag


def unpack_scan(key: Optional[bytes], data: bytes, allow_unsigned: bool = False):
    """(seq, t_boot_s, points (N, 3)) or None for a malformed or unauthenticated datagram."""
    if len(data) < _SCAN_HEADER.size + _TAG:
        return None
    magic, seq, t, n = _SCAN_HEADER.unpack_from(data)
    if magic != _SCAN_MAGIC or len(data) != _SCAN_HEADER.size + 12 * n + _TAG:
        return None
    body, tag = data[:-_TAG], data[-_TAG:]
    if key is not None:
        good = hmac.compare_digest(hmac.new(key, body, hashlib.sha256).digest()[:_TAG], tag)
        if not good and not allow_unsigned:
            return None
    pts = np.frombuffer(body, dtype=np.float32, offset=_SCAN_HEADER.size).reshape(n, 3).astype(float)
    if not np.all(np.isfinite(pts)):
        return None
    return seq, t, pts


# ---------------------------------------------------------------------------------------------
# Companion side: the link that feeds an ExternalVehicle


@dataclass
class LinkParams:
    command_rate_hz: float = 500.0      # rotor commands sent at most this often
    telemetry_timeout_s: float = 0.05   # no telemetry for longer → link lost (logged)
    timesync_rate_hz: float = 10.0
    heartbeat_rate_hz: float = 1.0
    stats_period_s: float = 0.5         # link statistics records
    allow_unsigned_telemetry: bool = False
    mode: str = "rotor"                 # "rotor" (Lua script) or "attitude" (SET_ATTITUDE_TARGET)

    def validate(self) -> None:
        from ._core import ConfigError

        if not 1.0 <= self.command_rate_hz <= 2000.0:
            raise ConfigError("link.command_rate_hz: must be in [1, 2000]")
        if not 0.001 <= self.telemetry_timeout_s <= 10.0:
            raise ConfigError("link.telemetry_timeout_s: must be in [0.001, 10]")
        if self.mode not in ("rotor", "attitude"):
            raise ConfigError("link.mode: must be rotor or attitude")


class TimeSync:
    """Vehicle boot clock ↔ host monotonic clock from TIMESYNC exchanges: offset from the
    exchange with the smallest round trip among the recent ones (least queueing)."""

    def __init__(self, window: int = 20):
        self.samples: list[tuple[int, int]] = []  # (rtt_ns, offset_ns = vehicle − host)
        self.window = window
        self.offset_ns: Optional[int] = None
        self.rtt_ns: Optional[int] = None

    def add(self, tc1_ns: int, ts1_ns: int, now_ns: int) -> None:
        rtt = now_ns - ts1_ns
        if rtt < 0 or tc1_ns <= 0:
            return
        self.samples.append((rtt, tc1_ns - (ts1_ns + now_ns) // 2))
        self.samples = self.samples[-self.window:]
        self.rtt_ns, self.offset_ns = min(self.samples)

    def to_host_s(self, vehicle_ns: int, arrival_ns: int) -> float:
        if self.offset_ns is None:
            return arrival_ns * 1e-9
        return (vehicle_ns - self.offset_ns) * 1e-9


class VehicleLink:
    """Companion side of the link: an ExternalVehicle for the FlightSystem, fed by a receive
    thread; a send thread forwards each new rotor command. No Python runs in the flight loops.

    >>> link = VehicleLink("udp:127.0.0.1:14600", key=load_key("key"), vehicle=vehicle_params)
    >>> link.start(); FlightSystem(world, params, link.vehicle) ...; link.stop()
    """

    def __init__(self, url: str, key: Optional[bytes], vehicle, params: Optional[LinkParams] = None,
                 external_params=None, bind_port: int = 0):
        from ._core import ExternalVehicle, ExternalVehicleParams

        self.params = params or LinkParams()
        self.params.validate()
        self.peer = parse_address(url)
        self.key = key
        self.vehicle_params = vehicle
        self.thrust_max_N = float(vehicle.rotor_thrust_max_N)
        self.vehicle = ExternalVehicle(external_params or ExternalVehicleParams())
        allow = self.params.allow_unsigned_telemetry
        self.ep = Endpoint(("127.0.0.1", bind_port), key, COMPANION_SYSID, COMPANION_COMPID, allow_unsigned=allow)
        self.lidar_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.lidar_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.lidar_sock.bind(("127.0.0.1", 0))
        self.timesync = TimeSync()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._pending_att: dict[int, tuple] = {}
        self._pending_pos: dict[int, tuple] = {}
        self._sent: dict[int, int] = {}  # seq → send time (ns)
        self._seq = 0
        self._last_w_B = np.zeros(3)
        self.rtt_ms: list[float] = []
        self.acks = 0
        self.commands_sent = 0
        self.telemetry_rx = 0
        self.scans_rx = 0
        self.scans_rejected = 0
        self.last_telemetry_ns: Optional[int] = None
        self.max_gap_s = 0.0
        self.link_lost = False
        self.events: list[tuple[float, str]] = []  # (host monotonic s, text)
        self.stats_records: list[dict] = []
        self.heartbeat_seen = threading.Event()
        self._last_stats = (time.monotonic(), 0, 0, 0)

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, wait_heartbeat_s: float = 5.0) -> None:
        # The receive thread must get the GIL within a fraction of the telemetry timeout while
        # the main thread writes logs: Python's default 5 ms switch interval is too coarse.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        for target, name in ((self._rx_loop, "link-rx"), (self._tx_loop, "link-tx"), (self._lidar_loop, "link-lidar")):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        if wait_heartbeat_s > 0 and not self.heartbeat_seen.wait(wait_heartbeat_s):
            self.stop()
            raise TimeoutError(f"no signed heartbeat from {self.peer[0]}:{self.peer[1]} within {wait_heartbeat_s} s")

    def stop(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        self._threads.clear()
        self.ep.close()
        self.lidar_sock.close()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    # -- threads -----------------------------------------------------------------------------
    def _tx_loop(self) -> None:
        period_ns = int(1e9 / self.params.command_rate_hz)
        next_sync = next_hb = 0
        last_seq = 0
        last_tx = 0
        while not self._stop.is_set():
            seq, _t_cmd, _thrust, _rpm = self.vehicle.wait_command(last_seq, 0.005)
            now = time.monotonic_ns()
            if seq != last_seq:
                early = last_tx + int(period_ns * 0.9) - now
                if early > 0:  # rate limit, then send the newest command
                    time.sleep(early * 1e-9)
                    seq, _t_cmd, _thrust, _rpm = self.vehicle.latest_command()
                    now = time.monotonic_ns()
                last_seq = seq
                if np.all(np.isfinite(_thrust)):
                    last_tx = now
                    self._send_command(_thrust, now)
            if now >= next_sync:
                next_sync = now + int(1e9 / self.params.timesync_rate_hz)
                self.ep.send(self.ep.mav.timesync_encode(0, now), self.peer)
            if now >= next_hb:
                next_hb = now + int(1e9 / self.params.heartbeat_rate_hz)
                self.ep.send(self.ep.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                                          mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE),
                             self.peer)
                self.ep.send(self.ep.mav.named_value_int_encode(0, b"DPC_LIDAR", self.lidar_sock.getsockname()[1]),
                             self.peer)
            self._check_link(now)

    def _send_command(self, thrust, now_ns: int) -> None:
        self._seq = (self._seq + 1) % SEQ_MOD
        with self._lock:
            self._sent[self._seq] = now_ns
            if len(self._sent) > 2000:
                for k in list(self._sent)[:1000]:
                    del self._sent[k]
        if self.params.mode == "rotor":
            msg = encode_rotor_command(self.ep.mav, self._seq, thrust, self.thrust_max_N, now_ns * 1e-9)
        else:
            w_sp, thr = attitude_target_from_rotor_command(thrust, self._last_w_B, self.vehicle_params)
            msg = encode_attitude_target(self.ep.mav, int(now_ns // 1_000_000) & 0xFFFFFFFF, w_sp, thr)
        self.ep.send(msg, self.peer)
        self.commands_sent += 1

    def send_command_now(self, thrust_N) -> int:
        """Sends one rotor command at once (bench, tests); returns its sequence number."""
        self._send_command(np.asarray(thrust_N, dtype=float), time.monotonic_ns())
        return self._seq

    def send_odometry(self, t_host_s: float, p_W, q_WB, v_W, w_B) -> None:
        """External odometry to the FC (ODOMETRY, local FRD world = NED here, body FRD)."""
        p, v = enu_to_ned(p_W), flu_to_frd(np.asarray(v_W, dtype=float))
        q = quat_flu_enu_to_frd_ned(q_WB)
        w = flu_to_frd(w_B)
        # velocity in the body frame (child_frame_id BODY_FRD): v_B = R_NED_FRDᵀ v_NED
        R = _rotation(q)
        v_b = R.T @ enu_to_ned(v_W)
        del v
        nan21 = [float("nan")] * 21
        msg = self.ep.mav.odometry_encode(int(t_host_s * 1e6), mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD,
                                          *map(float, p), list(map(float, q)), *map(float, v_b), *map(float, w),
                                          nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_VIO, 100)
        self.ep.send(msg, self.peer)

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            for m, addr in self.ep.receive(0.005):
                if addr != self.peer:
                    continue  # only the vehicle we talk to
                self._handle(m, time.monotonic_ns())

    def _lidar_loop(self) -> None:
        self.lidar_sock.settimeout(0.05)
        while not self._stop.is_set():
            try:
                data, _addr = self.lidar_sock.recvfrom(1 << 17)
            except (socket.timeout, OSError):
                continue
            r = unpack_scan(self.key, data, self.params.allow_unsigned_telemetry)
            if r is None:
                self.scans_rejected += 1
                continue
            _seq, t_boot, pts = r
            self.scans_rx += 1
            self.vehicle.push_scan(self.timesync.to_host_s(int(t_boot * 1e9), time.monotonic_ns()),
                                   np.ascontiguousarray(pts.T))

    def _handle(self, m, now_ns: int) -> None:
        t = m.get_type()
        ts = self.timesync
        if t == "HIGHRES_IMU":
            self._telemetry(now_ns)
            self.vehicle.push_imu(ts.to_host_s(m.time_usec * 1000, now_ns),
                                  frd_to_flu([m.xacc, m.yacc, m.zacc]), frd_to_flu([m.xgyro, m.ygyro, m.zgyro]))
        elif t == "SCALED_IMU":
            self._telemetry(now_ns)
            self.vehicle.push_imu(ts.to_host_s(m.time_boot_ms * 1_000_000, now_ns),
                                  frd_to_flu(np.array([m.xacc, m.yacc, m.zacc]) * 9.80665e-3),
                                  frd_to_flu(np.array([m.xgyro, m.ygyro, m.zgyro]) * 1e-3))
        elif t == "ESC_TELEMETRY_1_TO_4":
            self._telemetry(now_ns)
            self.vehicle.push_rotor_speed(now_ns * 1e-9, np.asarray(m.rpm, dtype=float))
        elif t == "ATTITUDE_QUATERNION":
            self._telemetry(now_ns)
            q = quat_frd_ned_to_flu_enu([m.q1, m.q2, m.q3, m.q4])
            w = frd_to_flu([m.rollspeed, m.pitchspeed, m.yawspeed])
            self._last_w_B = w
            self._pair(m.time_boot_ms, att=(q, w), now_ns=now_ns)
        elif t == "LOCAL_POSITION_NED":
            self._telemetry(now_ns)
            self._pair(m.time_boot_ms, pos=(ned_to_enu([m.x, m.y, m.z]), ned_to_enu([m.vx, m.vy, m.vz])), now_ns=now_ns)
        elif t == "NAMED_VALUE_FLOAT" and m.name == ACK_NAME:
            with self._lock:
                sent = self._sent.pop(int(m.value), None)
            if sent is not None:
                self.acks += 1
                self.rtt_ms.append((now_ns - sent) * 1e-6)
                if len(self.rtt_ms) > 100000:
                    del self.rtt_ms[:50000]
        elif t == "TIMESYNC":
            if m.tc1 != 0:
                ts.add(m.tc1, m.ts1, now_ns)
        elif t == "HEARTBEAT":
            self._telemetry(now_ns)
            self.heartbeat_seen.set()

    def _pair(self, t_ms: int, now_ns: int, att=None, pos=None) -> None:
        if att is not None:
            other = self._pending_pos.pop(t_ms, None)
            if other is None:
                self._pending_att[t_ms] = att
        else:
            other = self._pending_att.pop(t_ms, None)
            if other is None:
                self._pending_pos[t_ms] = pos
        if other is None:
            for d in (self._pending_att, self._pending_pos):
                while len(d) > 8:
                    d.pop(next(iter(d)))
            return
        (q, w), (p, v) = (att, other) if att is not None else (other, pos)
        self.vehicle.push_odometry(self.timesync.to_host_s(t_ms * 1_000_000, now_ns), p, q, v, w)

    def _telemetry(self, now_ns: int) -> None:
        self.telemetry_rx += 1
        with self._lock:
            if self.link_lost:
                self.link_lost = False
                gap = (now_ns - self.last_telemetry_ns) * 1e-9 if self.last_telemetry_ns else 0.0
                self.events.append((now_ns * 1e-9, f"telemetry back after {gap * 1e3:.0f} ms"))
            if self.last_telemetry_ns is not None:
                self.max_gap_s = max(self.max_gap_s, (now_ns - self.last_telemetry_ns) * 1e-9)
            self.last_telemetry_ns = now_ns

    def _check_link(self, now_ns: int) -> None:
        with self._lock:
            if (self.last_telemetry_ns is not None and not self.link_lost
                    and now_ns - self.last_telemetry_ns > self.params.telemetry_timeout_s * 1e9):
                self.link_lost = True
                self.events.append((now_ns * 1e-9, f"telemetry lost (> {self.params.telemetry_timeout_s * 1e3:.0f} ms)"))
        t0, rx0, tx0, ack0 = self._last_stats
        now_s = now_ns * 1e-9
        if now_s - t0 >= self.params.stats_period_s:
            dt = now_s - t0
            rtt = self.rtt_ms[-500:]
            tx, ack = self.commands_sent - tx0, self.acks - ack0
            rec = {"t_mono_s": now_s, "telemetry_hz": (self.telemetry_rx - rx0) / dt, "command_hz": tx / dt,
                   "ack_hz": ack / dt, "loss": max(0.0, 1.0 - ack / tx) if tx else None,
                   "rtt_median_ms": float(np.median(rtt)) if rtt else None,
                   "rtt_p99_ms": float(np.percentile(rtt, 99)) if rtt else None,
                   "timesync_rtt_ms": self.timesync.rtt_ns * 1e-6 if self.timesync.rtt_ns is not None else None,
                   "link_lost": self.link_lost, "max_gap_ms": self.max_gap_s * 1e3,
                   "malformed": self.ep.stats.malformed, "truncated": self.ep.stats.truncated,
                   "rejected_signature": self.ep.stats.rejected_signature,
                   "rejected_unsigned": self.ep.stats.rejected_unsigned, "scans": self.scans_rx}
            self.stats_records.append(rec)
            self._last_stats = (now_s, self.telemetry_rx, self.commands_sent, self.acks)

    def drain_stats(self) -> tuple[list[dict], list[tuple[float, str]]]:
        """Link statistics records and events since the last call (host monotonic stamps)."""
        with self._lock:
            recs, self.stats_records = self.stats_records, []
            ev, self.events = self.events, []
        return recs, ev


def _rotation(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def default_key_path() -> Path:
    return Path(os.environ.get("DAPCF_MAVLINK_KEY", Path.home() / ".config" / "dapcf" / "mavlink.key"))


def resolve_key(path: Optional[str], insecure: bool) -> Optional[bytes]:
    """The signing key (None only with insecure=True); a missing key file is an error."""
    if insecure:
        return None
    p = Path(path) if path else default_key_path()
    if not p.exists():
        raise FileNotFoundError(f"signing key {p} not found (give --key FILE, set DAPCF_MAVLINK_KEY, "
                                f"or --insecure to run without MAVLink signing)")
    return load_key(p)
