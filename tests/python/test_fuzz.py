"""A CI-sized fuzz run (dapcf.bench.fuzz): seeded malformed tunnel, scene, vehicle and mission files
and fly arguments, each in a worker process under an address-space limit and a per-case timeout.
No case may end in a traceback, a hang or a crash, and every rejection is one line of at most
limits.MESSAGE_LIMIT characters naming the file or the option. The longer run is
``python -m dapcf.bench fuzz --cases 2000 --json`` (docs/inputs.md)."""
import json

import pytest

from dapcf import limits
from dapcf.bench import fuzz


def test_the_generator_is_seeded_and_covers_every_entry():
    a = [c.to_json() for c in fuzz.Generator(7).cases(60)]
    b = [c.to_json() for c in fuzz.Generator(7).cases(60)]
    assert a == b
    assert {c["kind"] for c in a} == set(fuzz.KINDS)
    assert a != [c.to_json() for c in fuzz.Generator(8).cases(60)]


def test_a_ci_sized_fuzz_run_finds_no_traceback_hang_or_long_message():
    rep = fuzz.fuzz(250, seed=0, timeout_s=20.0, memory_mb=3072, e2e=3)
    bad = {k: rep[k] for k in fuzz.BAD_COUNTS}
    assert all(v == 0 for v in bad.values()), (bad, json.dumps(rep["failures"])[:3000])
    assert rep["cases"] == rep["rejected"] + rep["accepted"] == 250
    # the mutations mostly break the file, and some are harmless (a value changed within bounds)
    assert rep["rejected"] > 150 and rep["accepted"] > 5
    for kind in fuzz.KINDS:
        assert rep["per_kind"][kind]["rejected"] > 0, kind
    assert len(rep["e2e"]) == 3 and all(r["exit"] == 2 and r["stderr_lines"] == 1 for r in rep["e2e"]), rep["e2e"]


def test_the_judge_counts_what_it_should(tmp_path):
    """The harness itself: a traceback, a hang, an over-long or unnamed message are counted."""
    case = fuzz.Case("vehicle", "test", {"vehicle.yaml": "mass_kg: 1\n"})
    counts = {k: 0 for k in ("rejected", "accepted", "tracebacks", "hangs", "crashes", "oversized_messages",
                             "unnamed_messages")}
    failures = []
    fuzz.judge(case, {"status": "traceback", "message": "TypeError", "message_len": 9, "names": []}, counts, failures, 400)
    fuzz.judge(case, {"status": "hang", "message": "", "message_len": 0, "names": []}, counts, failures, 400)
    fuzz.judge(case, {"status": "rejected", "message": "x" * 50, "message_len": 10 ** 7, "names": ["vehicle.yaml"]},
               counts, failures, 400)
    fuzz.judge(case, {"status": "rejected", "message": "mass_kg: bad", "message_len": 12, "names": ["vehicle.yaml"]},
               counts, failures, 400)
    fuzz.judge(case, {"status": "rejected", "message": "vehicle.yaml: a\nb", "message_len": 16, "names": ["vehicle.yaml"]},
               counts, failures, 400)
    assert counts == {"rejected": 3, "accepted": 0, "tracebacks": 1, "hangs": 1, "crashes": 0,
                      "oversized_messages": 2, "unnamed_messages": 2}


@pytest.mark.parametrize("script, status", [
    ("import time; time.sleep(60)", "hang"),  # never answers: killed at the timeout
    ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); sys.stdin.readline(); "
     "bytearray(4 << 30)", "crash"),  # blows its address-space limit
])
def test_a_worker_that_hangs_or_blows_its_memory_is_counted_not_waited_for(monkeypatch, script, status):
    import subprocess
    import sys
    import time

    w = fuzz.Worker(memory_mb=1024)
    monkeypatch.setattr(w, "start", lambda: setattr(w, "proc", subprocess.Popen(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
        text=True)))
    t0 = time.perf_counter()
    try:
        res = w.run(fuzz.Case("vehicle", "x", {"vehicle.yaml": "mass_kg: 1\n"}), timeout_s=2.0)
    finally:
        w.stop()
    assert res["status"] == status
    assert time.perf_counter() - t0 < 10.0


def test_the_bench_command_reports_counts_as_json(capsys):
    assert fuzz.main(["--cases", "10", "--seed", "3", "--e2e", "0", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    for k in ("cases", "rejected", "accepted", "tracebacks", "hangs", "oversized_messages", "wall_s", "case_ms_median"):
        assert k in rep
    assert rep["cases"] == 10 and rep["message_limit"] == limits.MESSAGE_LIMIT
    with pytest.raises(SystemExit):
        fuzz.main(["--cases", "x"])
    assert fuzz.main(["--cases", "0"]) == 2
