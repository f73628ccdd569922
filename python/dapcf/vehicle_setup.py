"""Set-up checks of the flight controller: ``python -m dapcf.vehicle check`` and ``provision-key``.

``check`` reads every parameter of the flight controller (PARAM_REQUEST_LIST, then
PARAM_REQUEST_READ for each index that did not arrive) and compares it with the one requirements
table, ``configs/ardupilot/requirements.yaml`` (docs/vehicle-setup.md's section "What `check`
checks" is generated from it: ``python -m dapcf.vehicle_setup docs --out docs/vehicle-setup.md``).
Each requirement is ok, wrong (with the fix) or missing; the exit status is 0 only when all hold.
With a signing key it also checks that the flight controller signs its replies with that key.

``provision-key`` sends SETUP_SIGNING with the companion's key over a link the user declares
trusted (the key travels in clear text), then checks with a signed exchange that the flight
controller answers signed requests, signing with that key.

This side is written with pymavlink (:class:`dapcf.link.Endpoint`), independently of the
simulated vehicle's C++ parameter server it is tested against.
"""
from __future__ import annotations

import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from . import limits
from .limits import ConfigError

GCS_SYSID, GCS_COMPID = 255, 190        # a ground station (MAV_COMP_ID_MISSIONPLANNER)
PARAM_NAME_RE = re.compile(r"^[A-Z0-9_]{1,16}$")
STATUSES = ("ok", "wrong", "missing")
# PARAM_REQUEST_READs in flight at once: ArduPilot queues at most 20 (GCS_Param.cpp's
# param_requests) and drops the rest.
REQUEST_BATCH = 10


def _config_dir() -> Path:
    from .config import CONFIG_DIR

    return Path(CONFIG_DIR) / "ardupilot"


def requirements_file() -> Path:
    return _config_dir() / "requirements.yaml"


def sim_params_file() -> Path:
    return _config_dir() / "sim_vehicle.parm"


# ---------------------------------------------------------------------------------------------
# ArduPilot's parameter files


def read_parm(path) -> list[tuple[str, float]]:
    """An ArduPilot parameter file: one ``NAME,VALUE`` (Mission Planner) or ``NAME VALUE``
    (MAVProxy) per line, ``#`` comments. Names 1-16 characters of A-Z, 0-9, _; values finite."""
    name = limits.path_text(path)
    text = limits.read_text(path)
    out: list[tuple[str, float]] = []
    seen: dict[str, int] = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in re.split(r"[,\s]+", line) if p]
        if len(parts) != 2:
            raise ConfigError(f"{name}:{n}: expected NAME,VALUE or NAME VALUE, got {limits.shown(line)}")
        pname, pvalue = parts
        if not PARAM_NAME_RE.match(pname):
            raise ConfigError(f"{name}:{n}: {limits.shown(pname)} is not an ArduPilot parameter name "
                              f"(1-16 characters of A-Z, 0-9, _)")
        try:
            v = float(pvalue)
        except ValueError:
            raise ConfigError(f"{name}:{n}: {pname}: {limits.shown(pvalue)} is not a number") from None
        if not math.isfinite(v):
            raise ConfigError(f"{name}:{n}: {pname}: value must be finite, got {limits.shown(pvalue)}")
        if pname in seen:
            raise ConfigError(f"{name}:{n}: {pname} given twice (first at line {seen[pname]})")
        seen[pname] = n
        out.append((pname, v))
    return out


# ---------------------------------------------------------------------------------------------
# The requirements table


@dataclass
class Requirement:
    name: str                      # as written (RC{n}_OPTION for a family)
    names: list[str]               # the parameters it can be met by
    equals: Optional[float] = None
    one_of: Optional[list[float]] = None
    lo: Optional[float] = None
    hi: Optional[float] = None
    above: Optional[tuple[str, float]] = None
    section: Optional[int] = None
    why: str = ""
    fix: str = ""

    def required_text(self) -> str:
        if self.equals is not None:
            text = _num(self.equals)
        elif self.one_of is not None:
            text = "one of " + ", ".join(_num(v) for v in self.one_of)
        elif self.lo is not None and self.hi is not None:
            text = f"{_num(self.lo)} to {_num(self.hi)}"
        elif self.lo is not None:
            text = f"≥ {_num(self.lo)}"
        else:
            text = f"≤ {_num(self.hi)}"
        if self.above:
            text += f", ≥ {self.above[0]} + {_num(self.above[1])}"
        return text

    def holds(self, v: float, params: dict[str, float]) -> bool:
        if self.equals is not None and not _same(v, self.equals):
            return False
        if self.one_of is not None and not any(_same(v, w) for w in self.one_of):
            return False
        if self.lo is not None and v < self.lo and not _same(v, self.lo):
            return False
        if self.hi is not None and v > self.hi and not _same(v, self.hi):
            return False
        if self.above:
            other = params.get(self.above[0])
            bound = None if other is None else other + self.above[1]
            if bound is None or (v < bound and not _same(v, bound)):
                return False
        return True


def _num(v: float) -> str:
    return f"{v:g}" if abs(v) < 1e6 else f"{v:.0f}"


def _same(a: float, b: float) -> bool:
    """Equal within float32 rounding (PARAM_VALUE carries a float)."""
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}: expected a number, got {limits.shown(value)}")
    return float(value)


_REQ_KEYS = {"name", "n", "equals", "one_of", "range", "above", "section", "why", "fix"}


def load_requirements(path=None) -> tuple[list[Requirement], list[dict]]:
    """(requirements, not_checked) of a requirements YAML file; ConfigError naming the entry."""
    path = path or requirements_file()
    fname = limits.path_text(path)
    doc = limits.parse_yaml(limits.read_text(path), fname)
    if not isinstance(doc, dict) or not isinstance(doc.get("requirements"), list) or not doc["requirements"]:
        raise ConfigError(f"{fname}: expected a mapping with a non-empty list 'requirements'")
    unknown_top = set(doc) - {"requirements", "not_checked"}
    if unknown_top:
        raise ConfigError(f"{fname}: unknown key {limits.shown(sorted(unknown_top)[0])}")
    reqs: list[Requirement] = []
    seen: set[str] = set()
    for i, e in enumerate(doc["requirements"]):
        where = f"{fname}: requirements[{i}]"
        if not isinstance(e, dict) or not isinstance(e.get("name"), str):
            raise ConfigError(f"{where}: expected a mapping with a name")
        where = f"{fname}: {limits.clip(e['name'], 40)}"
        extra = set(e) - _REQ_KEYS
        if extra:
            raise ConfigError(f"{where}: unknown key {limits.shown(sorted(extra)[0])}")
        name = e["name"]
        if "{n}" in name:
            n = e.get("n")
            if not (isinstance(n, list) and len(n) == 2 and all(isinstance(k, int) for k in n) and 0 <= n[0] <= n[1] <= 32):
                raise ConfigError(f"{where}: a {{n}} family needs n: [first, last] (0-32)")
            names = [name.replace("{n}", str(k)) for k in range(n[0], n[1] + 1)]
        else:
            if "n" in e:
                raise ConfigError(f"{where}: n is only for names with {{n}}")
            names = [name]
        for nm in names:
            if not PARAM_NAME_RE.match(nm):
                raise ConfigError(f"{where}: {limits.shown(nm)} is not an ArduPilot parameter name")
        if name in seen:
            raise ConfigError(f"{where}: listed twice")
        seen.add(name)
        kinds = [k for k in ("equals", "one_of", "range") if k in e]
        if len(kinds) != 1:
            raise ConfigError(f"{where}: needs exactly one of equals, one_of, range")
        r = Requirement(name=name, names=names, why=str(e.get("why", "")), section=e.get("section"))
        if "equals" in e:
            r.equals = _number(e["equals"], f"{where}: equals")
        elif "one_of" in e:
            if not isinstance(e["one_of"], list) or not e["one_of"]:
                raise ConfigError(f"{where}: one_of must be a non-empty list")
            r.one_of = [_number(v, f"{where}: one_of") for v in e["one_of"]]
        else:
            rg = e["range"]
            if not isinstance(rg, list) or len(rg) != 2 or rg == [None, None]:
                raise ConfigError(f"{where}: range must be [lo, hi] (null for no bound on one side)")
            r.lo = None if rg[0] is None else _number(rg[0], f"{where}: range")
            r.hi = None if rg[1] is None else _number(rg[1], f"{where}: range")
            if r.lo is not None and r.hi is not None and r.lo > r.hi:
                raise ConfigError(f"{where}: range lo > hi")
        if "above" in e:
            ab = e["above"]
            if not (isinstance(ab, list) and len(ab) == 2 and isinstance(ab[0], str) and PARAM_NAME_RE.match(ab[0])):
                raise ConfigError(f"{where}: above must be [OTHER_PARAMETER, margin]")
            r.above = (ab[0], _number(ab[1], f"{where}: above"))
        if r.section is not None and (not isinstance(r.section, int) or isinstance(r.section, bool)):
            raise ConfigError(f"{where}: section must be an integer")
        r.fix = str(e["fix"]) if "fix" in e else f"set {name} to {r.required_text()}"
        reqs.append(r)
    not_checked = doc.get("not_checked") or []
    if not isinstance(not_checked, list) or not all(isinstance(x, dict) and isinstance(x.get("name"), str)
                                                    for x in not_checked):
        raise ConfigError(f"{fname}: not_checked must be a list of {{name, why}}")
    return reqs, not_checked


def evaluate(reqs: list[Requirement], params: dict[str, float]) -> list[dict]:
    """One row per requirement: name, status (ok / wrong / missing), value, required, why, fix."""
    rows = []
    for r in reqs:
        present = [(n, params[n]) for n in r.names if n in params]
        row = {"name": r.name, "required": r.required_text(), "why": r.why, "fix": r.fix}
        if not present:
            row.update(status="missing", value=None, parameter=None)
        else:
            good = [(n, v) for n, v in present if r.holds(v, params)]
            n, v = (good or present)[0]
            row.update(status="ok" if good else "wrong", value=v, parameter=n)
            if len(r.names) > 1 and not good:
                row["value"] = None  # a family: no single value is "the" wrong one
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------------
# Reading the flight controller's parameters (pymavlink)


@dataclass
class ParamRead:
    values: dict[str, float] = field(default_factory=dict)
    types: dict[str, int] = field(default_factory=dict)
    count: Optional[int] = None
    indices: set = field(default_factory=set)
    retried: int = 0                # indices fetched by PARAM_REQUEST_READ after the list
    unsigned: int = 0               # replies without a signature
    other_key: int = 0              # replies signed with another key
    signed: int = 0                 # replies signed with our key


def _param_id(m) -> str:
    pid = m.param_id
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.rstrip("\0")


class FcClient:
    """A ground-station endpoint talking to the flight controller at ``url`` (loopback UDP)."""

    def __init__(self, url: str, key: Optional[bytes], target=(1, 1), strict_signing: bool = False):
        from . import link as L

        self.peer = L.parse_address(url)
        self.target = target
        # With a key: sign requests; accept unsigned replies too (unless strict) so that a flight
        # controller that does not sign is reported rather than just silent.
        # Stamps from the wall clock only: after SETUP_SIGNING the flight controller signs up to a
        # minute ahead (load_signing_key), and a station that adopted that time would leave its
        # signing stream (this system, component and link id) ahead of the next station started
        # within the minute, whose requests would then be refused as replays.
        self.ep = L.Endpoint(("127.0.0.1", 0), key, GCS_SYSID, GCS_COMPID, allow_unsigned=not strict_signing,
                             follow_peer_timestamps=False)
        self.key = key

    def close(self) -> None:
        self.ep.close()

    def send(self, msg) -> None:
        self.ep.send(msg, self.peer)

    def _from_target(self, m, addr) -> bool:
        return addr == self.peer and m.get_srcSystem() == self.target[0]

    def receive(self, timeout_s: float):
        for m, addr in self.ep.receive(timeout_s):
            if self._from_target(m, addr):
                yield m

    def read_all(self, timeout_s: float = 3.0, quiet_s: float = 0.5, retries: int = 3) -> ParamRead:
        """Every parameter: the list, then each missing index by PARAM_REQUEST_READ (``retries``
        rounds). TimeoutError if nothing arrives within timeout_s."""
        mav = self.ep.mav
        out = ParamRead()
        t_end = time.monotonic() + timeout_s
        self.send(mav.param_request_list_encode(*self.target))
        last = time.monotonic()
        next_resend = last + 1.0
        while True:
            now = time.monotonic()
            if out.count is not None and len(out.indices) >= out.count:
                break
            if out.count is None and now > t_end:
                raise TimeoutError("no PARAM_VALUE")
            if out.count is not None and now - last > quiet_s:
                break
            if out.count is None and now > next_resend:  # the request itself may be lost
                self.send(mav.param_request_list_encode(*self.target))
                next_resend = now + 1.0
            for m in self.receive(0.05):
                if m.get_type() == "PARAM_VALUE":
                    self._note(out, m)
                    last = time.monotonic()
        for _ in range(retries):
            missing = sorted(set(range(out.count)) - out.indices) if out.count else []
            if not missing:
                break
            for k in range(0, len(missing), REQUEST_BATCH):
                batch = set(missing[k:k + REQUEST_BATCH])
                for i in sorted(batch):
                    self.send(mav.param_request_read_encode(self.target[0], self.target[1], b"", i))
                t_batch = time.monotonic() + quiet_s
                while time.monotonic() < t_batch and batch - out.indices:
                    for m in self.receive(0.05):
                        if m.get_type() == "PARAM_VALUE":
                            before = len(out.indices)
                            self._note(out, m)
                            out.retried += len(out.indices) - before
        return out

    def read_names(self, out: ParamRead, names, quiet_s: float = 0.5) -> None:
        """PARAM_REQUEST_READ by name for each of names (one round), into out."""
        mav = self.ep.mav
        names = list(names)
        for k in range(0, len(names), REQUEST_BATCH):
            batch = names[k:k + REQUEST_BATCH]
            for n in batch:
                self.send(mav.param_request_read_encode(self.target[0], self.target[1], n.encode(), -1))
            t_end = time.monotonic() + quiet_s
            while time.monotonic() < t_end and not set(batch) <= set(out.values):
                for m in self.receive(0.05):
                    if m.get_type() == "PARAM_VALUE":
                        self._note(out, m)

    def _note(self, out: ParamRead, m) -> None:
        name = _param_id(m)
        if not name:
            return
        if m._signed:
            out.signed += 1
        elif m._msgbuf[0] == 0xFD and m._msgbuf[2] & 0x01:
            out.other_key += 1
        else:
            out.unsigned += 1
        out.values[name] = float(m.param_value)
        out.types[name] = int(m.param_type)
        if out.count is None and m.param_count > 0:
            out.count = int(m.param_count)
        if m.param_index != 0xFFFF and (out.count is None or m.param_index < out.count):
            out.indices.add(int(m.param_index))

    def read_one(self, name: str, timeout_s: float = 1.0):
        """PARAM_VALUE for one name (PARAM_REQUEST_READ by name), or None."""
        mav = self.ep.mav
        t_end = time.monotonic() + timeout_s
        next_send = 0.0
        while time.monotonic() < t_end:
            if time.monotonic() >= next_send:
                self.send(mav.param_request_read_encode(self.target[0], self.target[1], name.encode(), -1))
                next_send = time.monotonic() + 0.25
            for m in self.receive(0.05):
                if m.get_type() == "PARAM_VALUE" and _param_id(m) == name:
                    return m
        return None

    def set_param(self, name: str, value: float, param_type: int, timeout_s: float = 1.0):
        """PARAM_SET, then the echoed PARAM_VALUE (None if none came)."""
        mav = self.ep.mav
        t_end = time.monotonic() + timeout_s
        next_send = 0.0
        while time.monotonic() < t_end:
            if time.monotonic() >= next_send:
                self.send(mav.param_set_encode(self.target[0], self.target[1], name.encode(), value, param_type))
                next_send = time.monotonic() + 0.25
            for m in self.receive(0.05):
                if m.get_type() == "PARAM_VALUE" and _param_id(m) == name:
                    return m
        return None


# ---------------------------------------------------------------------------------------------
# The commands


def check(url: str, key: Optional[bytes], requirements=None, timeout_s: float = 3.0) -> dict:
    """The check's report: rows, signing, counts, ok."""
    reqs, _ = load_requirements(requirements)
    fc = FcClient(url, key)
    try:
        read = fc.read_all(timeout_s=timeout_s)
        complete = read.count is not None and len(read.indices) >= read.count
        if not complete:  # the list stayed incomplete: ask for the required ones by name
            wanted = sorted({n for r in reqs for n in r.names} - set(read.values))
            if wanted:
                fc.read_names(read, wanted)
    finally:
        fc.close()
    rows = evaluate(reqs, read.values)
    signing = None
    if key is not None:
        replies = read.signed + read.unsigned + read.other_key
        if read.other_key:
            signing = {"status": "wrong", "fix": "the flight controller signs with another key: provision this one "
                       "over USB (python -m dapcf.vehicle provision-key --trusted)"}
        elif read.unsigned:
            signing = {"status": "wrong", "fix": "the flight controller does not sign: give it the key over a trusted "
                       "link (python -m dapcf.vehicle provision-key --trusted)"}
        else:
            signing = {"status": "ok", "fix": ""}
        signing.update(replies=replies, signed=read.signed, unsigned=read.unsigned, other_key=read.other_key)
    ok = all(r["status"] == "ok" for r in rows) and (signing is None or signing["status"] == "ok")
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    return {"ok": ok, "connect": url, "parameters_read": len(read.values), "param_count": read.count,
            "list_complete": complete, "retried": read.retried, "counts": counts, "signing": signing, "requirements": rows}


def provision_key(url: str, key: bytes, current_key: Optional[bytes] = None, timeout_s: float = 3.0) -> dict:
    """SETUP_SIGNING with ``key`` (signed with ``current_key`` if the flight controller has one
    and the link is not USB), then a signed PARAM_REQUEST_READ whose reply must be signed with
    ``key``. Also reports whether an unsigned request is still answered (on ArduPilot's USB
    channel it always is)."""
    from . import link as L

    if key == bytes(32):
        raise ConfigError("--key: an all-zero key (ArduPilot turns signing off with it)")
    sender = FcClient(url, current_key, strict_signing=True)
    verifier = FcClient(url, key, strict_signing=True)
    plain = FcClient(url, None)
    try:
        accepted = False
        attempts = 0
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end and not accepted:
            attempts += 1
            sender.send(sender.ep.mav.setup_signing_encode(sender.target[0], sender.target[1], list(key),
                                                           L.signing_timestamp_now()))
            m = verifier.read_one("SYSID_THISMAV", timeout_s=0.5)
            accepted = m is not None and m._signed
        unsigned_answered = None
        if accepted:
            unsigned_answered = plain.read_one("SYSID_THISMAV", timeout_s=0.5) is not None
    finally:
        for c in (sender, verifier, plain):
            c.close()
    return {"ok": accepted, "connect": url, "attempts": attempts, "signed_exchange": accepted,
            "unsigned_still_answered": unsigned_answered}


# ---------------------------------------------------------------------------------------------
# The generated section of docs/vehicle-setup.md

DOC_BEGIN = "<!-- generated by python -m dapcf.vehicle_setup docs: begin -->"
DOC_END = "<!-- generated by python -m dapcf.vehicle_setup docs: end -->"


def docs_block(path=None) -> str:
    reqs, not_checked = load_requirements(path)
    lines = [DOC_BEGIN, "", "| parameter | required | step | why |", "|---|---|---|---|"]
    for r in reqs:
        name = r.name.replace("{n}", "x")
        lines.append(f"| `{name}` | {r.required_text()} | {r.section if r.section is not None else ''} | {r.why} |")
    if not_checked:
        lines += ["", "Named above but not checked: " + "; ".join(
            f"`{x['name']}` ({x.get('why', '')})" for x in not_checked) + "."]
    lines += ["", DOC_END]
    return "\n".join(lines)


def update_docs(doc_path) -> bool:
    """Rewrites the generated block of doc_path; True if it changed."""
    text = Path(doc_path).read_text()
    if DOC_BEGIN not in text or DOC_END not in text:
        raise ConfigError(f"{doc_path}: no generated block ({DOC_BEGIN!r} ... {DOC_END!r})")
    head, rest = text.split(DOC_BEGIN, 1)
    _, tail = rest.split(DOC_END, 1)
    new = head + docs_block() + tail
    Path(doc_path).write_text(new)
    return new != text


def _print_check(rep: dict) -> None:
    for r in rep["requirements"]:
        if r["status"] == "ok":
            print(f"ok       {r['parameter']} = {_num(r['value'])}")
        elif r["status"] == "wrong":
            shown = f" = {_num(r['value'])}" if r["value"] is not None else ""
            print(f"WRONG    {r['parameter'] if r['value'] is not None else r['name']}{shown} "
                  f"(required {r['required']}): {r['fix']} ({r['why']})")
        else:
            print(f"MISSING  {r['name']} (required {r['required']}): {r['fix']}")
    s = rep["signing"]
    if s is None:
        print("signing  not checked (--insecure)")
    elif s["status"] == "ok":
        print(f"ok       signing: {s['signed']} replies signed with the key")
    else:
        print(f"WRONG    signing: {s['fix']}")
    c = rep["counts"]
    print(f"{'all set' if rep['ok'] else 'NOT READY'}: {c['ok']} ok, {c['wrong']} wrong, {c['missing']} missing "
          f"of {len(rep['requirements'])} requirements ({rep['parameters_read']} parameters read)")


def _key_arg(path: Optional[str], insecure: bool, option: str = "--key") -> Optional[bytes]:
    from . import link as L

    if insecure:
        return None
    p = path if path else str(L.default_key_path())
    if not path and not os.path.exists(p):
        raise ConfigError(f"{option}: signing key {p} not found (give {option} FILE, set DAPCF_MAVLINK_KEY, "
                          f"or --insecure)")
    try:
        return L.load_key(p)
    except ConfigError as e:
        raise ConfigError(f"{option}: {e}") from None


def main_check(argv: list[str]) -> int:
    import json

    ap = limits.ArgumentParser(prog="python -m dapcf.vehicle check",
                               description="Reads the flight controller's parameters and checks the set-up.")
    ap.add_argument("--connect", required=True, metavar="URL", help="udp:127.0.0.1:PORT (loopback only)")
    ap.add_argument("--key", metavar="FILE", help="signing key file (default $DAPCF_MAVLINK_KEY or "
                    "~/.config/dapcf/mavlink.key); the flight controller must sign with it")
    ap.add_argument("--insecure", action="store_true", help="unsigned requests; signing not checked")
    ap.add_argument("--requirements", metavar="FILE", help="requirements table (default "
                    "configs/ardupilot/requirements.yaml)")
    ap.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the first reply")
    ap.add_argument("--json", action="store_true", help="print the report as one JSON object")
    args = ap.parse_args(argv)
    try:
        from . import link as L

        L.parse_address(args.connect)
        if not 0.1 <= args.timeout <= 60.0:
            raise ConfigError("--timeout: must be in [0.1, 60] s")
        if args.key and args.insecure:
            raise ConfigError("--key and --insecure exclude each other")
        key = _key_arg(args.key, args.insecure)
        if args.requirements:
            try:
                load_requirements(args.requirements)
            except ConfigError as e:
                raise ConfigError(f"--requirements: {e}") from None
        rep = check(args.connect, key, args.requirements, timeout_s=args.timeout)
    except TimeoutError:  # before OSError, its base
        print(limits.one_line(f"dapcf.vehicle check: no PARAM_VALUE from {args.connect} within {args.timeout:g} s "
                              "(wrong port, or a signed flight controller ignoring requests without its key)"),
              file=sys.stderr)
        return 1
    except (ConfigError, ValueError, OSError) as e:
        print(limits.one_line(f"dapcf.vehicle check: {e}"), file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep))
    else:
        _print_check(rep)
    return 0 if rep["ok"] else 1


def main_provision(argv: list[str]) -> int:
    import json

    ap = limits.ArgumentParser(prog="python -m dapcf.vehicle provision-key",
                               description="Sends the signing key to the flight controller (SETUP_SIGNING) "
                                           "over a trusted link and checks a signed exchange with it.")
    ap.add_argument("--connect", required=True, metavar="URL", help="udp:127.0.0.1:PORT (loopback only)")
    ap.add_argument("--key", required=True, metavar="FILE", help="the companion's key file (hex, raw or passphrase)")
    ap.add_argument("--trusted", action="store_true",
                    help="declare the link trusted: the key travels in clear text (USB, or a cable you control)")
    ap.add_argument("--current-key", metavar="FILE", help="the key the flight controller has now, if any "
                    "(needed to re-key over a signed telemetry link; USB accepts unsigned frames)")
    ap.add_argument("--timeout", type=float, default=3.0, help="seconds to retry until the signed exchange works")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object")
    args = ap.parse_args(argv)
    try:
        from . import link as L

        L.parse_address(args.connect)
        if not args.trusted:
            raise ConfigError("--trusted: required: SETUP_SIGNING carries the key in clear text, so send it only "
                              "over a link you trust (USB) and say so with --trusted")
        if not 0.1 <= args.timeout <= 60.0:
            raise ConfigError("--timeout: must be in [0.1, 60] s")
        key = _key_arg(args.key, False)
        current = _key_arg(args.current_key, False, "--current-key") if args.current_key else None
        rep = provision_key(args.connect, key, current, timeout_s=args.timeout)
    except (ConfigError, ValueError, OSError) as e:
        print(limits.one_line(f"dapcf.vehicle provision-key: {e}"), file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep))
    elif rep["ok"]:
        tail = ("; unsigned requests are still answered (a USB link, where ArduPilot accepts unsigned frames)"
                if rep["unsigned_still_answered"] else "; unsigned requests are refused")
        print(f"key provisioned: the flight controller answers signed requests, signing with the key{tail}")
    else:
        print(limits.one_line(f"dapcf.vehicle provision-key: no signed reply with the new key from {args.connect} "
                              f"after {rep['attempts']} SETUP_SIGNING (it may have another key: give --current-key, "
                              "or provision over USB)"), file=sys.stderr)
    return 0 if rep["ok"] else 1


def main(argv: Optional[list[str]] = None) -> int:
    ap = limits.ArgumentParser(prog="python -m dapcf.vehicle_setup")
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("docs", help="rewrite the generated requirements table of docs/vehicle-setup.md")
    d.add_argument("--out", required=True, metavar="FILE")
    args = ap.parse_args(argv)
    try:
        changed = update_docs(args.out)
    except (ConfigError, OSError) as e:
        print(limits.one_line(f"dapcf.vehicle_setup: {e}"), file=sys.stderr)
        return 2
    print(f"{args.out}: {'updated' if changed else 'unchanged'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
