"""python -m dapcf.bench fuzz [--cases N] [--seed S] [--e2e K] [--json]

Malformed inputs against every entry of the flight stack: tunnel, scene, vehicle and mission
files and ``python -m dapcf.fly`` arguments, mutated from the real files in configs/ (and the
merged mission of ``fly --print-config``, which holds every parameter): type changes, huge, tiny,
subnormal and non-finite numbers, integers beyond 64 bits, deep nesting, YAML aliases (billion
laughs, self-reference), tags, binary and non-UTF-8 bytes, truncation, long strings and lists,
odd keys, and special files (directory, FIFO, /dev/zero, a symlink to it, oversized files).

Each case runs in a worker process under an address-space limit (``--memory-mb``) and a per-case
timeout (``--timeout``); a case that exceeds either kills the worker (counted as a hang or a crash)
and a fresh worker takes the next case. The in-process check is what ``fly`` does before it flies:
load and validate the files, build the world and the flight parameters. ``--e2e K`` also runs K
cases end to end as ``python -m dapcf.fly`` subprocesses. Reports counts (cases, rejected,
accepted, tracebacks, hangs, crashes, oversized_messages, unnamed_messages: a rejection whose
message does not name the file or the option) and timing; exit status 1 if any count that should
be 0 is not.
"""
from __future__ import annotations

import argparse
import base64
import copy
import json
import math
import os
import random
import select
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

KINDS = ("tunnel", "scene", "vehicle", "mission", "cli")
BAD_COUNTS = ("tracebacks", "hangs", "crashes", "oversized_messages", "unnamed_messages")

# ---- case generation (parent) -----------------------------------------------------------------

HUGE_NUMBERS = [1e308, -1e308, 1e12, -1e12, 1e-320, -5e-324, 2.2e-308, float("nan"), float("inf"), float("-inf"),
                2 ** 64, 2 ** 63, -(2 ** 63) - 1, 2 ** 31, -(2 ** 31) - 1, 10 ** 400, 0, -1, 0.0, -0.0, 1e-9, 1e9]
ODD_VALUES = ["", "x" * 5000, "a\0b", "nan", "1e3", "0x10", "\u202e\u0007\n", True, None, [], {}, [1, 2, 3],
              {"a": 1}, [[1, 2], [3]], "~", "yes"]
YAML_SNIPPETS = [
    "!!python/object/apply:os.system ['true']", "!!binary aGVsbG8=", "2001-12-14", "!!set {a, b}", "0o777",
    "1_000", ".NaN", "-.inf", "0b101", "&x [*x]", "[*undefined]", "{? [1, 2] : 3}", "!custom 3",
]


def _billion_laughs(levels: int = 9, width: int = 9) -> str:
    lines = ['a0: &a0 "lol"']
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + f"\nmass_kg: *a{levels}\n"


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _leaves(v, path + (k,))
        if not node:
            out.append(path)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _leaves(v, path + (i,))
        if not node:
            out.append(path)
    else:
        out.append(path)
    return out


def _set(node: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _dump(doc: Any) -> str:
    import yaml

    return yaml.dump(doc, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False, allow_unicode=True,
                     width=10 ** 9)


@dataclass
class Case:
    kind: str
    op: str
    files: dict = field(default_factory=dict)  # name -> text | bytes | {"special": ...}
    argv: list = field(default_factory=list)    # cli: fly arguments ({dir} replaced by the case dir)

    def to_json(self) -> dict:
        files = {}
        for name, v in self.files.items():
            if isinstance(v, bytes):
                files[name] = {"b64": base64.b64encode(v).decode()}
            elif isinstance(v, str):
                files[name] = {"text": v}
            else:
                files[name] = v
        return {"kind": self.kind, "op": self.op, "files": files, "argv": self.argv}


def base_documents() -> dict[str, list[tuple[str, dict]]]:
    """The real files of configs/ (and missions) that the mutations start from."""
    import yaml

    from .. import config
    from ..fly import FlightConfig, effective_mission_yaml

    docs: dict[str, list[tuple[str, dict]]] = {}
    for kind, folder in (("tunnel", "tunnels"), ("scene", "scenes"), ("vehicle", "vehicles")):
        docs[kind] = [(p.name, yaml.safe_load(p.read_text())) for p in sorted((config.CONFIG_DIR / folder).glob("*.yaml"))]
    full = yaml.safe_load(effective_mission_yaml(FlightConfig(tunnel="straight")))
    docs["mission"] = [("full.yaml", full),
                       ("short.yaml", {"tunnel": "straight", "seed": 4, "params": {"speed": {"alpha_v": 0.2},
                                                                                   "mission": {"max_duration_s": 8.0}}}),
                       ("files.yaml", {"tunnel_file": "{dir}/tunnel.yaml", "vehicle": "{dir}/vehicle.yaml"})]
    return docs


class Generator:
    """Seeded malformed inputs; the same seed gives the same cases."""

    def __init__(self, seed: int):
        self.rng = random.Random(seed)
        self.docs = base_documents()
        self._text: dict[str, str] = {}

    def _doc(self, kind: str) -> tuple[str, Any]:
        name, doc = self.rng.choice(self.docs[kind])
        return name, copy.deepcopy(doc)

    def _mutate_doc(self, doc: Any) -> tuple[str, Any]:
        rng = self.rng
        if not isinstance(doc, dict):  # an earlier mutation replaced the whole document
            return "as_is", doc
        leaves = _leaves(doc)
        path = rng.choice(leaves) if leaves else ()
        op = rng.choice(["number", "number", "number", "type", "type", "unknown_key", "delete", "long_list",
                         "nest", "odd_key", "drop_all"])
        if not path and op in ("number", "type", "delete", "nest"):
            op = "unknown_key"
        if op == "number":
            _set(doc, path, rng.choice(HUGE_NUMBERS))
        elif op == "type":
            _set(doc, path, copy.deepcopy(rng.choice(ODD_VALUES)))
        elif op == "nest":
            v: Any = 1.0
            for _ in range(rng.choice([5, 20, 31, 40])):
                v = [v] if rng.random() < 0.5 else {"k": v}
            _set(doc, path, v)
        elif op == "delete" and isinstance(doc, dict):
            node = doc
            for p in path[:-1]:
                node = node[p]
            del node[path[-1]]
        elif op == "long_list":
            item = rng.choice([{"kind": "straight", "length_m": 1.0}, 0.5, {"s_m": 1.0, "width_m": 0.6, "height_m": 0.6}])
            key = rng.choice(["pieces", "profile", "boxes", "inertia_kg_m2", "walls", "allow_unsigned_ids"])
            doc[key] = [copy.deepcopy(item) for _ in range(rng.choice([4, 201, 300, 2001]))]
        elif op == "odd_key":
            doc[rng.choice([1, 2.5, "", "k" * 3000, "a\nb", "mass_kg ", "MASS_KG", "params.x", "<<"])] = 1
        elif op == "drop_all":
            doc = rng.choice([{}, [], None, 1, "text", [doc]])
        else:
            doc["bogus_field"] = 1
        return op, doc

    def _text_mutation(self, text: str) -> tuple[str, Any]:
        rng = self.rng
        op = rng.choice(["truncate", "binary", "latin1", "utf16", "nul", "snippet", "deep", "laughs", "self_alias",
                         "huge_scalar", "huge_int", "tabs", "multi_doc", "control", "many_items"])
        if op == "many_items":  # a list far beyond its bound, written as text (fast to make)
            key = rng.choice(["pieces", "profile", "boxes", "walls", "fans", "openings"])
            item = rng.choice(["{kind: straight, length_m: 0.5}", "{s_m: 1.0, width_m: 0.6, height_m: 0.6}", "1"])
            return op, text + f"\n{key}: [" + ", ".join([item] * rng.choice([5000, 20000, 30000])) + "]\n"
        if op == "truncate":
            return op, text[: rng.randrange(len(text) + 1)]
        if op == "binary":
            return op, bytes(rng.randrange(256) for _ in range(rng.choice([16, 500, 5000])))
        if op == "latin1":
            return op, (text + "\nname: caf\xe9\n").encode("latin-1", "replace")
        if op == "utf16":
            return op, text.encode("utf-16")
        if op == "nul":
            i = rng.randrange(len(text) + 1)
            return op, (text[:i] + "\0" + text[i:]).encode()
        if op == "snippet":
            lines = text.splitlines() or ["x: 1"]
            i = rng.randrange(len(lines))
            key = lines[i].split(":")[0] if ":" in lines[i] else "x"
            lines[i] = f"{key}: {rng.choice(YAML_SNIPPETS)}"
            return op, "\n".join(lines) + "\n"
        if op == "deep":
            n = rng.choice([33, 100, 1000, 5000, 50000])
            return op, "mass_kg: " + "[" * n + "1" + "]" * n + "\n"
        if op == "laughs":
            return op, _billion_laughs(rng.choice([5, 9]), rng.choice([9, 10]))
        if op == "self_alias":
            return op, text + "\nrec: &r [1, *r]\n" if rng.random() < 0.5 else "a: &a {b: *a}\n"
        if op == "huge_scalar":
            return op, text + "\nname: " + "y" * rng.choice([5000, 200000]) + "\n"
        if op == "huge_int":
            return op, text + "\nseed: " + "9" * rng.choice([30, 4000, 5000]) + "\n"
        if op == "tabs":
            return op, text.replace("  ", "\t")
        if op == "multi_doc":
            return op, text + "\n---\n" + text
        return op, text + "\nname: \"\\x07\\x1b[31m\\u2028red\"\n"

    def _special(self) -> tuple[str, dict]:
        op = self.rng.choice(["directory", "fifo", "dev_zero", "symlink_dev_zero", "missing", "oversized", "empty",
                              "empty_mapping", "comment_only"])
        if op == "oversized":
            return op, {"text": "# " + "x" * (1 << 20) + "\nmass_kg: 1.0\n"}
        if op == "empty":
            return op, {"text": ""}
        if op == "empty_mapping":
            return op, {"text": "{}\n"}
        if op == "comment_only":
            return op, {"text": "# nothing here\n"}
        return op, {"special": op}

    def _base_text(self, kind: str, i: int = 0) -> str:
        name, doc = self.docs[kind][i]
        if name not in self._text:
            self._text[name] = _dump(doc)
        return self._text[name]

    def file_case(self, kind: str) -> Case:
        name, doc = self._doc(kind)
        r = self.rng.random()
        if r < 0.55:
            op, doc = self._mutate_doc(doc)
            if self.rng.random() < 0.25:  # a second mutation
                op2, doc = self._mutate_doc(doc)
                op = f"{op}+{op2}"
            payload: Any = _dump(doc)
        elif r < 0.9:
            if name not in self._text:
                self._text[name] = _dump(doc)
            op, payload = self._text_mutation(self._text[name])
        else:
            op, payload = self._special()
        fname = {"tunnel": "tunnel.yaml", "scene": "scene.yaml", "vehicle": "vehicle.yaml", "mission": "mission.yaml"}[kind]
        files: dict = {fname: payload}
        if kind == "mission" and name == "files.yaml":
            files["tunnel.yaml"] = self._base_text("tunnel")
            files["vehicle.yaml"] = self._base_text("vehicle")
        return Case(kind, f"{name}:{op}", files)

    def cli_case(self) -> Case:
        rng = self.rng
        options = {
            "--tunnel": ["straight", "curved", "spiral", "", "x" * 100000],
            "--tunnel-file": ["{dir}/tunnel.yaml", "{dir}", "/dev/zero", "{dir}/missing.yaml", "x" * 5000, "-"],
            "--mission": ["{dir}/mission.yaml", "/dev/null", "{dir}"],
            "--vehicle": ["dapcf-250", "{dir}/vehicle.yaml", "../../etc/passwd", "no-such", "x" * 5000, "/dev/zero"],
            "--speed-policy": ["fixed", "adaptive", "warp"],
            "--v-fixed": ["0.5", "nan", "inf", "-1", "1e309", "1e-320", "9" * 5000, "0x10", "abc"],
            "--controller": ["mdnmpc", "pid"], "--solver": ["rti", "acados"],
            "--seed": ["0", "-1", str(2 ** 63), str(2 ** 64), "9" * 5000, "1.5", "x"],
            "--log": ["{dir}/f.mcap", "{dir}", "/proc/version/x.mcap", "x" * 5000],
            "--plot": ["{dir}/f.png", "{dir}"], "--report": ["{dir}/r.html", "{dir}"],
            "--link-mode": ["rotor", "warp"], "--bogus": ["1"], "--print-config": [None], "--realtime": [None],
        }
        argv: list = []
        for _ in range(rng.choice([1, 2, 3, 4])):
            opt = rng.choice(list(options))
            val = rng.choice(options[opt])
            argv.append(opt)
            if val is not None and rng.random() < 0.95:
                argv.append(val)
        files = {"tunnel.yaml": self._base_text("tunnel"), "vehicle.yaml": self._base_text("vehicle"),
                 "mission.yaml": self._base_text("mission", 1)}
        if rng.random() < 0.3:  # a malformed file behind a valid option
            kind = rng.choice(["tunnel", "vehicle", "mission"])
            sub = self.file_case(kind)
            files.update({k: v for k, v in sub.files.items() if k == f"{kind}.yaml"})
            argv += {"tunnel": ["--tunnel-file", "{dir}/tunnel.yaml"], "vehicle": ["--vehicle", "{dir}/vehicle.yaml"],
                     "mission": ["--mission", "{dir}/mission.yaml"]}[kind]
        return Case("cli", "argv", files, argv)

    def cases(self, n: int) -> list[Case]:
        out = []
        for i in range(n):
            kind = KINDS[i % len(KINDS)]
            out.append(self.cli_case() if kind == "cli" else self.file_case(kind))
        return out


# ---- the worker (a separate process under resource limits) -------------------------------------

def _materialise(case: dict, d: Path) -> None:
    for name, v in case["files"].items():
        p = d / name
        if "b64" in v:
            p.write_bytes(base64.b64decode(v["b64"]))
        elif "text" in v:
            p.write_text(v["text"].replace("{dir}", str(d)), encoding="utf-8", errors="surrogatepass")
        else:
            special = v["special"]
            if special == "directory":
                p.mkdir()
            elif special == "fifo":
                os.mkfifo(p)
            elif special == "dev_zero":
                p.symlink_to("/dev/zero")  # the name stays the case's; opening it opens the device
            elif special == "symlink_dev_zero":
                (d / "link").symlink_to("/dev/zero")
                p.symlink_to(d / "link")
            # "missing": nothing


def _check_in_process(case: dict, d: Path) -> Any:
    """What fly does with the input before it flies; returns None or raises."""
    from .. import fly, tunnels
    from ..vehicles import load_vehicle

    kind = case["kind"]
    if kind == "tunnel":
        spec = tunnels.load_tunnel(d / "tunnel.yaml")
        tunnels.World(spec)
        tunnels.load_corridor(d / "tunnel.yaml")
    elif kind == "scene":
        tunnels.World(tunnels.load_scene(d / "scene.yaml"))
    elif kind == "vehicle":
        cfg = fly.FlightConfig(tunnel="straight", vehicle=str(d / "vehicle.yaml"))
        cfg.flight_params()
    elif kind == "mission":
        args, cfg = fly.parse_args(["--mission", str(d / "mission.yaml")])
        cfg.flight_params()
        cfg.world()
    else:
        argv = [a.replace("{dir}", str(d)) for a in case["argv"]]
        args, cfg = fly.parse_args(argv)
        if args.print_config:
            fly.effective_mission_yaml(cfg)
        else:
            cfg.flight_params()
            cfg.world()
    return None


def _run_case(case: dict) -> dict:
    import contextlib
    import io
    import traceback

    from .._core import ConfigError

    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        d = Path(tmp)
        _materialise(case, d)
        err = io.StringIO()
        t0 = time.perf_counter()
        status, message = "accepted", ""
        try:
            with contextlib.redirect_stderr(err):
                _check_in_process(case, d)
        except ConfigError as e:
            status, message = "rejected", str(e)
        except SystemExit as e:  # argparse: its one line is on stderr
            status, message = ("rejected" if e.code == 2 else "traceback"), err.getvalue().rstrip("\n")
        except MemoryError:
            status, message = "crash", "MemoryError"
        except BaseException as e:  # noqa: BLE001 — what the fuzzer exists to find
            status = "traceback"
            message = f"{type(e).__name__}: {e}"[:2000] + " | " + "".join(traceback.format_tb(e.__traceback__)[-3:])[:2000]
        ms = (time.perf_counter() - t0) * 1e3
        names = [n for n in case["files"]] + [str(d)] + [a.replace("{dir}", str(d))[:200] for a in case["argv"]
                                                         if len(a) > 1]
    return {"status": status, "message_len": len(message), "message": message[:2000], "ms": ms, "names": names}


def worker(memory_mb: int) -> None:
    """Read cases (JSON lines) on stdin, answer each with one JSON line on stdout."""
    import resource

    from .. import fly  # noqa: F401  (import before the limit: the case timing excludes it)

    limit = memory_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    out = sys.stdout
    sys.stdout = sys.stderr  # nothing a case prints can corrupt the protocol
    out.write("ready\n")
    out.flush()
    for line in sys.stdin:
        res = _run_case(json.loads(line))
        out.write(json.dumps(res) + "\n")
        out.flush()


class Worker:
    def __init__(self, memory_mb: int):
        self.memory_mb = memory_mb
        self.proc: Optional[subprocess.Popen] = None

    def start(self) -> None:
        code = f"from dapcf.bench.fuzz import worker; worker({int(self.memory_mb)})"
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, env=dict(os.environ), text=True, bufsize=1)
        # The imports (numpy, pydantic, the C++ core) are not part of any case's time budget.
        ready, _, _ = select.select([self.proc.stdout], [], [], 300.0)
        if not ready or self.proc.stdout.readline().strip() != "ready":
            self.stop()
            raise RuntimeError("dapcf.bench fuzz: the worker process did not start")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None

    def run(self, case: Case, timeout_s: float) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        assert self.proc and self.proc.stdin and self.proc.stdout
        try:
            self.proc.stdin.write(json.dumps(case.to_json()) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            self.stop()
            return {"status": "crash", "message": "worker died", "message_len": 0, "ms": 0.0, "names": []}
        t0 = time.perf_counter()
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        if not ready:
            self.stop()
            return {"status": "hang", "message": "", "message_len": 0, "ms": timeout_s * 1e3, "names": []}
        line = self.proc.stdout.readline()
        if not line:
            rc = self.proc.wait()
            self.proc = None
            return {"status": "crash", "message": f"worker exited {rc}", "message_len": 0,
                    "ms": (time.perf_counter() - t0) * 1e3, "names": []}
        return json.loads(line)


# ---- judging and the end-to-end runs -------------------------------------------------------------

def names_input(case: Case, message: str, names: list) -> bool:
    """A rejection names the file (its name or path) or, for the command line, an option, or a
    field path of the file's struct."""
    if any(str(n) in message for n in names if n):
        return True
    if case.kind == "cli":
        return any(a.startswith("--") and a in message for a in case.argv) or "argument" in message \
            or "tunnel:" in message or "vehicle:" in message or "connect:" in message
    return False


def judge(case: Case, res: dict, counts: dict, failures: list, message_limit: int) -> None:
    status = res["status"]
    key = {"accepted": "accepted", "rejected": "rejected", "traceback": "tracebacks", "hang": "hangs",
           "crash": "crashes"}[status]
    counts[key] += 1
    bad = status in ("traceback", "hang", "crash")
    if status == "rejected":
        msg = res["message"]
        if res["message_len"] > message_limit or "\n" in msg:
            counts["oversized_messages"] += 1
            bad = True
        if not names_input(case, msg, res["names"]):
            counts["unnamed_messages"] += 1
            bad = True
    if bad and len(failures) < 20:
        failures.append({"kind": case.kind, "op": case.op, "status": status, "argv": [a[:80] for a in case.argv],
                         "message": res["message"][:600]})


def run_e2e(case: Case, timeout_s: float) -> dict:
    """``python -m dapcf.fly`` on one case: exit status, stderr lines, whether a traceback printed."""
    with tempfile.TemporaryDirectory(prefix="fuzz-e2e-") as tmp:
        d = Path(tmp)
        _materialise(case.to_json(), d)
        if case.kind == "cli":
            argv = [a.replace("{dir}", str(d)) for a in case.argv]
        else:
            argv = {"tunnel": ["--tunnel-file"], "scene": ["--tunnel-file"], "vehicle": ["--tunnel", "straight", "--vehicle"],
                    "mission": ["--mission"]}[case.kind] + [str(d / f"{case.kind}.yaml")]
        argv = argv + ["--json", "--log", str(d / "flight.mcap")]
        t0 = time.perf_counter()
        try:
            out = subprocess.run([sys.executable, "-m", "dapcf.fly", *argv], capture_output=True, text=True,
                                 timeout=timeout_s, errors="replace")
        except subprocess.TimeoutExpired:
            return {"op": case.op, "status": "hang", "s": timeout_s}
        lines = out.stderr.strip().splitlines()
        return {"op": case.op, "kind": case.kind, "exit": out.returncode, "stderr_lines": len(lines),
                "traceback": "Traceback" in out.stderr, "log_written": (d / "flight.mcap").exists(),
                "s": round(time.perf_counter() - t0, 2), "stderr": out.stderr.strip()[:300]}


def fuzz(n: int, seed: int = 0, timeout_s: float = 10.0, memory_mb: int = 3072, e2e: int = 0,
         e2e_timeout_s: float = 120.0) -> dict:
    """Run ``n`` seeded cases (and ``e2e`` of them end to end); the report as a dict."""
    from .. import limits

    t0 = time.perf_counter()
    cases = Generator(seed).cases(n)
    counts = {k: 0 for k in ("cases", "rejected", "accepted", "tracebacks", "hangs", "crashes", "oversized_messages",
                             "unnamed_messages")}
    counts["cases"] = n
    failures: list = []
    times: list[float] = []
    per_kind: dict = {k: {"cases": 0, "rejected": 0, "accepted": 0} for k in KINDS}
    w = Worker(memory_mb)
    rejected: list[Case] = []
    try:
        for case in cases:
            res = w.run(case, timeout_s)
            if res["status"] == "rejected" and case.kind != "scene":
                rejected.append(case)
            judge(case, res, counts, failures, limits.MESSAGE_LIMIT)
            times.append(res["ms"])
            pk = per_kind[case.kind]
            pk["cases"] += 1
            if res["status"] in ("accepted", "rejected"):
                pk[res["status"]] += 1
    finally:
        w.stop()
    e2e_runs = []
    if e2e:
        # Cases the in-process check rejected, of every kind in turn: fly must exit 2 with one line.
        by_kind = {k: [c for c in rejected if c.kind == k] for k in KINDS}
        picks: list[Case] = []
        while len(picks) < e2e and any(by_kind.values()):
            for k in KINDS:
                if by_kind[k] and len(picks) < e2e:
                    picks.append(by_kind[k].pop(0))
        e2e_runs = [run_e2e(c, e2e_timeout_s) for c in picks]
        for r in e2e_runs:
            if r.get("status") == "hang":
                counts["hangs"] += 1
            elif r["traceback"] or r["exit"] != 2 or r["stderr_lines"] != 1:
                counts["tracebacks"] += 1
                failures.append({"kind": r["kind"], "op": r["op"], "status": "e2e", "argv": [], "message": r["stderr"]})
    times.sort()
    wall = time.perf_counter() - t0
    return {"seed": seed, **counts, "per_kind": per_kind, "message_limit": limits.MESSAGE_LIMIT,
            "timeout_s": timeout_s, "memory_mb": memory_mb, "wall_s": round(wall, 2),
            "case_ms_median": round(times[len(times) // 2], 2) if times else None,
            "case_ms_max": round(times[-1], 2) if times else None, "e2e": e2e_runs, "failures": failures}


def main(argv: Optional[list[str]] = None) -> int:
    from .. import limits

    ap = limits.ArgumentParser(prog="python -m dapcf.bench fuzz", description=__doc__.split("\n\n")[1])
    ap.add_argument("--cases", type=int, default=500, help="number of cases (default 500)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=10.0, help="per-case limit [s] (default 10)")
    ap.add_argument("--memory-mb", type=int, default=3072, help="address-space limit of the worker (default 3072)")
    ap.add_argument("--e2e", type=int, default=3, help="cases also run as python -m dapcf.fly (default 3)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not (1 <= args.cases <= 10 ** 6 and 0 <= args.seed < 2 ** 63 and 0.1 <= args.timeout <= 600
            and 256 <= args.memory_mb <= 1 << 20 and 0 <= args.e2e <= 100) or not math.isfinite(args.timeout):
        print("dapcf.bench fuzz: --cases in [1, 1e6], --seed >= 0, --timeout in [0.1, 600], --memory-mb >= 256, "
              "--e2e in [0, 100]", file=sys.stderr)
        return 2
    rep = fuzz(args.cases, args.seed, args.timeout, args.memory_mb, args.e2e)
    if args.json:
        print(json.dumps(rep))
    else:
        for k in ("cases", "rejected", "accepted", *BAD_COUNTS, "wall_s", "case_ms_median", "case_ms_max"):
            print(f"{k:20s} {rep[k]}")
        for f in rep["failures"]:
            print(f"  {f['status']}: {f['kind']} {f['op']} {f['argv']}: {f['message'][:200]}")
    return 1 if any(rep[k] for k in BAD_COUNTS) else 0


if __name__ == "__main__":
    sys.exit(main())
