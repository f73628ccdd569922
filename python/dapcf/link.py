"""The vehicle link: MAVLink 2 between the companion computer and the flight controller.

The data path is C++ (``dapcf._core.CompanionLink`` on the companion, ``MavlinkSimVehicle`` in
``python -m dapcf.vehicle``; the MAVLink C library is generated at build time from pymavlink's
dialect XML): its own threads frame, check signatures, convert frames and feed the
ExternalVehicle. This module sets it up (addresses, keys, parameters) and turns its counters
into link statistics. The pymavlink pieces below (:class:`Endpoint`, the encode/decode helpers,
:func:`pack_scan`) are the protocol written a second way: tests use them as an independent
peer, attacker and reference.

Protocol (what ``firmware/ardupilot/dapcf_rotor.lua`` consumes and ``python -m dapcf.vehicle``
speaks):

* **Rotor command, companion → FC, 200–500 Hz.** ``SET_ACTUATOR_CONTROL_TARGET`` (#139, common
  set, in every ArduPilot parser, and not handled by stock Copter, so it reaches the Lua script
  through ``mavlink:register_rx_msgid`` and nothing else acts on it): ``group_mlx = 4``
  (:data:`CMD_GROUP`), ``target_system/component`` the FC, ``time_usec`` the companion's monotonic
  clock, ``controls[0..3]`` rotor thrust as a fraction of the maximum rotor thrust (0..1) in
  DESIGN §2 rotor order (= ArduPilot quad-X motors 1..4), ``controls[4]`` a 24-bit sequence
  number (exact in a float), ``controls[5]`` 1 to stop the motors, ``controls[6]`` the vehicle's
  session, ``controls[7]`` the companion's session (integers in [1, 2^24)).
  One message carries all four rotors; a NAMED_VALUE_FLOAT series would take four messages and
  could tear between rotors.
* **Sessions.** The vehicle numbers its boots (DPC_BOOT, persisted) and announces the current
  one, signed, as ``NAMED_VALUE_FLOAT`` ``DPC_BOOT`` once a second; a command counts only with
  that number, so a recording from an earlier boot is refused. The companion draws its session
  at random when its link starts; a signed command with another companion session takes over
  (its sequence starts afresh), so a restarted companion regains control. Within one boot the
  signing timestamp, which must grow on a stream, refuses replays (docs/link.md).
* **Acknowledgement, FC → companion.** ``NAMED_VALUE_FLOAT`` name ``DPC_SEQ`` with the sequence
  of an accepted command (``gcs:send_named_float`` in Lua): command round trip and loss.
* **Fallback for stock firmware.** ``SET_ATTITUDE_TARGET`` body rates + normalised thrust in
  GUIDED_NOGPS (``LinkParams(mode="attitude")``, ``dapcf.fly --link-mode attitude``): type_mask
  128 (attitude ignored), body rates FRD, thrust = collective / (4 · rotor_thrust_max_N). The
  companion turns each rotor command into the rate the FC's rate loop should reach,
  ω_sp = ω + J⁻¹(τ − ω × Jω)·``attitude_rate_time_constant_s``; the FC's rate loop replaces INDI.
  No acknowledgement (stock firmware sends none). ``python -m dapcf.vehicle --firmware stock``
  flies it with an ArduPilot-style rate PID (docs/link.md).
* **Telemetry, FC → companion.** ``HIGHRES_IMU`` (FRD), ``ESC_TELEMETRY_1_TO_4`` (rpm),
  ``ATTITUDE_QUATERNION`` + ``LOCAL_POSITION_NED`` with one ``time_boot_ms`` (paired into one
  odometry sample), ``HEARTBEAT``, ``TIMESYNC`` replies. External odometry out: ``ODOMETRY``.
* **LiDAR.** Not a flight-controller stream: the sensor talks to the companion directly (a
  Livox sends UDP). The simulated vehicle sends its scans as :func:`pack_scan` datagrams to the
  port the companion announces (NAMED_VALUE_INT ``DPC_LIDAR``), authenticated with an
  HMAC-SHA256 tag under the same key; or, as an emulated Livox Mid-360, the sensor's own SDK2
  point packets, which the companion assembles into frames with per-point times in C++
  (``LinkParams(lidar_input="livox-sdk2")``, ``cpp/include/dapcf/link/livox_sdk2.hpp``; a real
  Mid-360 sends them to 192.168.1.50:56301 by default, docs/link.md).

Security: MAVLink 2 signing on by default with a 32-byte key from a file (:func:`load_key`).
Signatures are checked before the replay timestamp is accepted (the C library does; pymavlink
records the timestamp first, so :class:`_MAVLink` reorders it: one forged packet with a
far-future timestamp must not lock the real sender out).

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
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ._core import TimeSync  # noqa: F401  (C++, link_protocol.hpp: the link's own clock mapping)

CMD_GROUP = 4
ACK_NAME = "DPC_SEQ"
SESSION_NAME = "DPC_BOOT"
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


MAX_KEY_FILE_BYTES = 4096  # 64 hex digits, 32 bytes, or a passphrase: never more than a page


def load_key(path: os.PathLike | str) -> bytes:
    """A signing key file: 64 hex digits, 32 raw bytes, or a passphrase (SHA-256 of its text,
    as MAVProxy's ``signing setup`` derives it). Read as a regular file of at most
    ``MAX_KEY_FILE_BYTES`` (:func:`dapcf.limits.read_bytes`: a directory, FIFO or device such as
    /dev/zero is a ConfigError naming the file, never a hang)."""
    from .limits import read_bytes

    data = read_bytes(path, MAX_KEY_FILE_BYTES)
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

    follow_peer_timestamps = True  # our outgoing stamps jump to a newer accepted one (pymavlink's rule)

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
        if self.follow_peer_timestamps:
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


LIDAR_INPUTS = ("datagram", "livox-sdk2")


def parse_host_port(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` (IPv4, any interface: a Mid-360 is on the vehicle's Ethernet) → (host, port)."""
    host, sep, port = str(text).rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        port_n = -1
    if not sep or not host or not 0 <= port_n < 65536:
        raise ValueError(f"{what}: expected HOST:PORT (e.g. 192.168.1.50:56301), got {text!r}")
    return host, port_n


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
                 allow_unsigned: bool = False, allow_unsigned_ids: tuple[int, ...] = (),
                 follow_peer_timestamps: bool = True):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(bind)
        self.address = self.sock.getsockname()
        self.mav = _MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = False
        self.mav.follow_peer_timestamps = follow_peer_timestamps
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
            if self.signed:  # never behind the wall clock (as the C++ endpoint): a receiver that
                # was given its key since refuses new streams older than its key's timestamp
                self.mav.signing.timestamp = max(self.mav.signing.timestamp, signing_timestamp_now())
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
                         motors_off: bool = False, target=(VEHICLE_SYSID, VEHICLE_COMPID), session=(0, 1)):
    """session: (the vehicle's DPC_BOOT, our companion session); 0 for the vehicle's is refused."""
    frac = np.clip(np.asarray(thrust_N, dtype=float) / thrust_max_N, 0.0, 1.0)
    controls = [float(frac[0]), float(frac[1]), float(frac[2]), float(frac[3]), float(seq % SEQ_MOD),
                1.0 if motors_off else 0.0, float(session[0]), float(session[1])]
    return mav.set_actuator_control_target_encode(int(t_mono_s * 1e6), CMD_GROUP, target[0], target[1], controls)


@dataclass
class RotorCommandMsg:
    seq: int
    thrust_frac: np.ndarray
    motors_off: bool
    time_usec: int
    vehicle_session: int = 0
    companion_session: int = 0


def decode_rotor_command(msg, system: int = VEHICLE_SYSID, component: int = VEHICLE_COMPID) -> Optional[RotorCommandMsg]:
    """The script's per-message rules: our group, addressed to us, all eight controls finite,
    fractions in [0, 1], integral sequence number and sessions (the companion's ≥ 1; the
    vehicle's is compared with its boot by the caller). None if any fails."""
    if msg.get_type() != "SET_ACTUATOR_CONTROL_TARGET" or msg.group_mlx != CMD_GROUP:
        return None
    if msg.target_system != system or msg.target_component not in (component, 0):
        return None
    c = np.asarray(msg.controls, dtype=float)
    if not np.all(np.isfinite(c)) or np.any(c[:4] < 0.0) or np.any(c[:4] > 1.0):
        return None
    for i in (4, 6, 7):
        if c[i] < (1 if i == 7 else 0) or c[i] >= SEQ_MOD or c[i] != math.floor(c[i]):
            return None
    return RotorCommandMsg(int(c[4]), c[:4].copy(), bool(c[5] >= 0.5), int(msg.time_usec), int(c[6]), int(c[7]))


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
    command_max_telemetry_age_s: float = 0.02  # no rotor command sent on telemetry older than this
    timesync_rate_hz: float = 10.0
    heartbeat_rate_hz: float = 1.0
    allow_unsigned_telemetry: bool = False
    mode: str = "rotor"                 # "rotor" (Lua script) or "attitude" (SET_ATTITUDE_TARGET)
    attitude_rate_time_constant_s: float = 0.05  # attitude mode: the FC rate loop's time constant
    lidar_input: str = "datagram"       # "datagram" (our HMAC scans) or "livox-sdk2" (a Mid-360's packets)
    lidar_listen: Optional[str] = None  # HOST:PORT of the LiDAR socket (None: the MAVLink host, any port)
    lidar_source: Optional[str] = None  # accept LiDAR packets from this IPv4 address only
    lidar_mount_position_B: tuple = (0.0, 0.0, 0.05)  # livox-sdk2: the sensor in the body frame [m]
    lidar_mount_rpy_deg: tuple = (0.0, 0.0, 0.0)      # livox-sdk2: its roll, pitch, yaw (z-y-x) [deg]

    def validate(self) -> None:
        self.to_core(("127.0.0.1", 1)).validate()

    def to_core(self, peer: tuple[str, int], bind_port: int = 0):
        from ._core import CompanionLinkParams, ConfigError, LidarInput, LinkCommandMode

        if self.mode not in ("rotor", "attitude"):
            raise ConfigError("link.mode: must be rotor or attitude")
        if self.lidar_input not in LIDAR_INPUTS:
            raise ConfigError(f"lidar_input: must be one of {', '.join(LIDAR_INPUTS)}, got {self.lidar_input!r}")
        p = CompanionLinkParams()
        p.vehicle_host, p.vehicle_port = peer
        p.bind_port = bind_port
        p.mode = getattr(LinkCommandMode, self.mode)
        for name in ("command_rate_hz", "telemetry_timeout_s", "command_max_telemetry_age_s", "timesync_rate_hz", "heartbeat_rate_hz",
                     "allow_unsigned_telemetry", "attitude_rate_time_constant_s"):
            setattr(p, name, getattr(self, name))
        p.lidar_input = getattr(LidarInput, self.lidar_input.replace("-", "_"))
        if self.lidar_listen:
            p.lidar_host, p.lidar_port = parse_host_port(self.lidar_listen, "lidar_listen")
        p.lidar_source_host = self.lidar_source or ""
        lv = p.livox
        lv.mount_position_B = np.asarray(self.lidar_mount_position_B, dtype=float)
        lv.mount_rpy_deg = np.asarray(self.lidar_mount_rpy_deg, dtype=float)
        p.livox = lv
        return p


class VehicleLink:
    """Companion side of the link: set-up and statistics around the C++ CompanionLink, whose
    own receive and transmit threads feed an ExternalVehicle for the FlightSystem and send each
    new rotor command. No Python runs in the data path.

    >>> link = VehicleLink("udp:127.0.0.1:14600", key=load_key("key"), vehicle=vehicle_params)
    >>> link.start(); FlightSystem(world, params, link.vehicle) ...; link.stop()
    """

    def __init__(self, url: str, key: Optional[bytes], vehicle, params: Optional[LinkParams] = None,
                 external_params=None, bind_port: int = 0):
        from ._core import CompanionLink, ExternalVehicle, ExternalVehicleParams

        self.params = params or LinkParams()
        self.peer = parse_address(url)
        self.key = key
        self.vehicle_params = vehicle
        if external_params is None:
            external_params = ExternalVehicleParams()
            if self.params.lidar_input == "livox-sdk2":
                # A Mid-360 frame at the full rate is 20 000 points (10 Hz); the mount is the sensor's.
                external_params.max_scan_points = int(self.params.to_core(self.peer).livox.max_frame_points)
                external_params.lidar_mount_position_B = np.asarray(self.params.lidar_mount_position_B, dtype=float)
        self.vehicle = ExternalVehicle(external_params)
        self.core = CompanionLink(self.params.to_core(self.peer, bind_port), vehicle, key, self.vehicle)
        self.stats_records: list[dict] = []
        self._last = (time.monotonic(), self.core.stats)
        self._started = False

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, wait_heartbeat_s: float = 5.0) -> None:
        self.core.start()
        self._started = True
        if wait_heartbeat_s > 0 and not self.core.wait_heartbeat(wait_heartbeat_s):
            self.stop()
            raise TimeoutError(f"no signed heartbeat from {self.peer[0]}:{self.peer[1]} within {wait_heartbeat_s} s")

    def stop(self) -> None:
        if self._started:
            self.core.stop()
            self._started = False

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    # -- commands ----------------------------------------------------------------------------
    def send_command_now(self, thrust_N) -> int:
        """Sends one rotor command at once (bench, tests); returns its sequence number."""
        return self.core.send_command_now(np.asarray(thrust_N, dtype=float))

    def send_rate_target_now(self, w_B, thrust_fraction: float) -> None:
        """Sends one SET_ATTITUDE_TARGET at once (tests): body rates FLU (FRD on the wire),
        thrust = collective / (4 · rotor_thrust_max_N)."""
        self.core.send_rate_target_now(np.asarray(w_B, dtype=float), float(thrust_fraction))

    def send_odometry(self, t_host_s: float, p_W, q_WB, v_W, w_B) -> None:
        """External odometry to the FC (ODOMETRY, local NED, body FRD)."""
        self.core.send_odometry(t_host_s, p_W, q_WB, v_W, w_B)

    # -- statistics --------------------------------------------------------------------------
    @property
    def stats(self) -> dict:
        return self.core.stats

    @property
    def acks(self) -> int:
        return self.core.stats["acks"]

    @property
    def commands_sent(self) -> int:
        return self.core.stats["commands_sent"]

    @property
    def scans_rx(self) -> int:
        return self.core.stats["scans_rx"]

    def take_round_trips_ms(self) -> np.ndarray:
        """Command round trips [ms] since the previous call (also consumed by drain_stats)."""
        return self.core.take_round_trips() * 1e3

    def drain_stats(self) -> tuple[list[dict], list[tuple[float, str]]]:
        """One link statistics record for the period since the previous call, and the events
        (host monotonic stamps)."""
        now = time.monotonic()
        s = self.core.stats
        t0, s0 = self._last
        dt = max(now - t0, 1e-9)
        rtt = self.take_round_trips_ms()
        tx, ack = s["commands_sent"] - s0["commands_sent"], s["acks"] - s0["acks"]
        rec = {"t_mono_s": now, "telemetry_hz": (s["telemetry_rx"] - s0["telemetry_rx"]) / dt, "command_hz": tx / dt,
               # Stock firmware acknowledges nothing: no loss figure in attitude mode.
               "ack_hz": ack / dt, "loss": max(0.0, 1.0 - ack / tx) if tx and self.params.mode == "rotor" else None,
               "rtt_median_ms": float(np.median(rtt)) if len(rtt) else None,
               "rtt_p99_ms": float(np.percentile(rtt, 99)) if len(rtt) else None,
               "timesync_rtt_ms": s["timesync_rtt_s"] * 1e3 if s["timesync_rtt_s"] is not None else None,
               "link_lost": s["link_lost"], "commands_withheld": s["commands_withheld"], "max_gap_ms": s["max_gap_s"] * 1e3,
               "malformed": s["malformed"], "truncated": s["truncated"],
               "rejected_signature": s["rejected_signature"], "rejected_unsigned": s["rejected_unsigned"],
               "scans": s["scans_rx"], "realtime": s["realtime"]}
        if self.params.lidar_input == "livox-sdk2":
            lv = s["livox"]
            rec["livox"] = {k: lv[k] for k in ("packets", "accepted", "bad_crc", "bad_length", "truncated", "bad_header",
                                               "lost_packets", "out_of_order", "frames", "clock_resets",
                                               "points", "no_return")}
        self._last = (now, s)
        self.stats_records.append(rec)
        return [rec], self.core.take_events()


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
