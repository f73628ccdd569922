"""python -m dapcf.bench link [--seconds S] [--rate HZ] [--json]

Command round trip over loopback: the companion side (dapcf.link.VehicleLink, C++ threads)
sends signed rotor commands at 500 Hz to the simulated MAVLink vehicle (dapcf.vehicle, its own
process, C++ physics at 1 kHz), which acknowledges each accepted command (NAMED_VALUE_FLOAT
DPC_SEQ, as the Lua script does). Round trip = acknowledgement arrival (C++ receive thread) −
command send (C++, just before sendto), host monotonic clock; Python only paces the sends.
Reports median_ms, p99_ms, max_ms and loss (commands never acknowledged).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench link", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rate", type=float, default=500.0, help="command rate [Hz]")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not (0.5 <= args.seconds <= 600 and 1 <= args.rate <= 2000):
        print("dapcf.bench link: --seconds in [0.5, 600], --rate in [1, 2000]", file=sys.stderr)
        return 2
    from .. import link as L
    from ..vehicles import load_vehicle

    with tempfile.TemporaryDirectory() as d:
        key_path = Path(d) / "key"
        L.write_key(key_path)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        veh = subprocess.Popen([sys.executable, "-m", "dapcf.vehicle", "--listen", f"udp:127.0.0.1:{port}", "--key",
                                str(key_path), "--duration", str(args.seconds + 10)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ))
        try:
            vp = load_vehicle()
            lk = L.VehicleLink(f"udp:127.0.0.1:{port}", L.load_key(key_path), vp)
            lk.start(wait_heartbeat_s=10.0)
            hover = np.full(4, vp.hover_thrust_per_rotor_N())
            period = 1.0 / args.rate
            time.sleep(0.5)  # settle (time sync, first scans)
            lk.take_round_trips_ms()
            acks0 = lk.acks
            n = 0
            t0 = time.monotonic()
            while time.monotonic() - t0 < args.seconds:
                lk.send_command_now(hover)
                n += 1
                target = t0 + n * period
                while True:
                    rem = target - time.monotonic()
                    if rem <= 0:
                        break
                    time.sleep(min(rem, 0.0005) if rem > 0.0006 else 0)
            time.sleep(0.05)
            rtt = lk.take_round_trips_ms()
            acks = lk.acks - acks0
            achieved = n / (time.monotonic() - t0 - 0.05)
            lk.stop()
        finally:
            veh.terminate()
            veh.wait(10)
    res = {"median_ms": float(np.median(rtt)) if len(rtt) else None,
           "p99_ms": float(np.percentile(rtt, 99)) if len(rtt) else None,
           "max_ms": float(rtt.max()) if len(rtt) else None,
           "loss": float(1.0 - acks / n) if n else None, "commands": n, "rate_hz": achieved,
           "signed": True}
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:12s} {v:.4f}" if isinstance(v, float) else f"{k:12s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
