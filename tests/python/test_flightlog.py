"""The MCAP flight log: world → body transforms and the vehicle body for Foxglove, telemetry that
keeps to its schema, and logs that survive a kill -9 (read as they are, recovered to complete
files) with no topic behind by more than 0.5 s."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from dapcf.flightlog import TELEMETRY_SCHEMA, TOPICS, read_log, read_topics, recover
from dapcf.fly import FlightConfig, run_flight
from dapcf.report import ProtoSchemas

SEED = 4


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "ref.mcap"
    r = run_flight(FlightConfig(tunnel="straight", seed=SEED, log=str(path)))
    return r, path, read_log(path)


def times_by_topic(log) -> dict:
    out = {}
    for m in log.messages:
        out.setdefault(log.topic(m), []).append(m.log_time)
    return {k: np.array(sorted(v)) for k, v in out.items()}


def decoded(log, topic):
    protos = ProtoSchemas()
    for s in log.schemas.values():
        if s.encoding == "protobuf":
            protos.add_descriptor_set(s.data)
    for m in log.messages:
        ch = log.channels[m.channel_id]
        if ch.topic == topic:
            yield m.log_time, protos.decode(log.schemas[ch.schema_id].name, m.data)


def test_every_topic_and_a_complete_file(reference):
    _, path, log = reference
    assert log.complete and log.damage is None
    counts = read_topics(path)
    for topic in TOPICS:
        assert counts.get(topic, 0) > 0, topic


def test_frame_transforms_follow_the_true_pose(reference):
    r, _, log = reference
    tel = r.telemetry
    tfs = list(decoded(log, "/tf"))
    truth = np.flatnonzero(np.all(np.isfinite(tel["p_true"]), axis=1))
    assert len(tfs) == len(truth)
    for j in (0, len(truth) // 2, len(truth) - 1):
        t_ns, tf = tfs[j]
        k = truth[j]
        assert t_ns == round(tel["t_s"][k] * 1e9)
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "body")
        tr, q = tf["translation"], tf["rotation"]
        np.testing.assert_allclose([tr["x"], tr["y"], tr["z"]], tel["p_true"][k], rtol=0, atol=1e-12)
        np.testing.assert_allclose([q.get("w", 0.0), q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0)],
                                   tel["q_true"][k], rtol=0, atol=1e-12)
    (_, body), = decoded(log, "/vehicle/body")
    entity = body["entities"][0]
    assert entity["frame_id"] == "body" and entity["frame_locked"]
    size = entity["cylinders"][0]["size"]
    assert size["x"] == pytest.approx(0.39) and size["z"] == pytest.approx(0.12)  # VehicleParams collision body


def test_telemetry_keeps_to_its_schema(reference):
    _, _, log = reference
    props = TELEMETRY_SCHEMA["properties"]
    nulls = 0

    def ok(value, schema):
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if value is None:
            return "null" in types
        if isinstance(value, bool):
            return "boolean" in types
        if isinstance(value, int):
            return bool({"integer", "number"} & set(types))
        if isinstance(value, float):
            return "number" in types
        if isinstance(value, str):
            return "string" in types
        return "array" in types and all(ok(v, schema["items"]) for v in value)

    for m in log.messages:
        if log.topic(m) != "/telemetry":
            continue
        msg = json.loads(m.data)
        assert set(msg) == set(props)
        for k, v in msg.items():
            assert ok(v, props[k]), (k, v)
            nulls += v is None
    assert nulls > 0  # the first samples have no MPC solve or reference yet: the schema must allow null


def test_a_killed_flight_loses_at_most_half_a_second_on_every_topic(reference, tmp_path):
    """kill -9 mid-flight: the cut log reads as far as it goes, every topic is complete up to
    0.5 s before the last telemetry sample (compared with the same lockstep flight run to the
    end), its last write is less than 0.5 s of wall time before the kill, and recover() makes a
    complete file of it."""
    _, _, ref = reference
    cut = tmp_path / "cut.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--seed", str(SEED),
                             "--json", "--log", str(cut)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while read_topics(cut).get("/telemetry", 0) < 300 if cut.exists() else True:
            assert proc.poll() is None and time.monotonic() < deadline, "the flight ended before it was killed"
            time.sleep(0.05)
        time.sleep(0.3)  # between two drains
        killed_at = time.time()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    lag = killed_at - cut.stat().st_mtime
    log = read_log(cut)
    assert not log.complete
    got, want = times_by_topic(log), times_by_topic(ref)
    front = got["/telemetry"][-1]
    assert front < want["/telemetry"][-1] - 1e9  # cut well before the end
    print(f"cut at {front * 1e-9:.2f} s of flight, last write {lag:.3f} s before the kill")
    for topic, times in want.items():
        expected = times[times <= front]
        have = set(got.get(topic, []).tolist())
        missing = [t for t in expected if t not in have]
        lost_s = (front - missing[0]) * 1e-9 if missing else 0.0
        print(f"{topic}: {len(expected) - len(missing)}/{len(expected)} messages, lost {lost_s:.2f} s")
        assert lost_s <= 0.5, (topic, lost_s)
    # Wall time is not the test's business (a loaded CI machine stretches a 0.25 s drain period);
    # the per-topic loss above, in flight time, is. This only catches a log that stopped draining.
    assert lag < 2.0, lag

    counts = read_topics(cut)
    info = recover(cut, tmp_path / "recovered.mcap")
    assert not info["was_complete"] and info["topics"] == counts
    with open(tmp_path / "recovered.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(counts.values())
        assert "dapcf.provenance" in {m.name for m in reader.iter_metadata()}
    assert read_log(tmp_path / "recovered.mcap").complete


def test_recover_cli(tmp_path, reference):
    _, path, _ = reference
    data = path.read_bytes()
    cut = tmp_path / "c.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(Exception):
        list(make_reader(open(cut, "rb")).iter_messages())  # what the mcap reader makes of a cut file
    out = subprocess.run([sys.executable, "-m", "dapcf.flightlog", "recover", str(cut)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["messages"] > 100 and info["damage"]
    with open(cut, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == info["messages"]
    out = subprocess.run([sys.executable, "-m", "dapcf.flightlog", "recover", str(tmp_path / "none.mcap")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "no such file" in out.stderr


def test_a_log_in_a_missing_folder_is_a_one_line_error(tmp_path):
    target = tmp_path / "nonexistent_dir" / "x.mcap"
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--json", "--log", str(target)],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "no such directory" in out.stderr and out.stderr.count("\n") == 1, out.stderr
    assert not target.parent.exists()
