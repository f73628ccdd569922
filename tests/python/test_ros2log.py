"""ROS 2 bags (fly --log-format ros2): read back with rosbags' AnyReader, which builds its types
from the definitions stored in the bag, and compared value by value with what was written."""
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from dapcf.fly import FlightConfig, run_flight  # noqa: E402
from dapcf.ros2log import TOPICS, Ros2Log  # noqa: E402


def read_bag(path):
    """Every message of the bag, deserialised: {topic: [(t_ns, msg), ...]}, and its metadata."""
    out = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return out, types, meta


def quat_wxyz(q):
    return np.array([q.w, q.x, q.y, q.z])


def rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    bag = tmp_path_factory.mktemp("ros2") / "flight-bag"
    r = run_flight(FlightConfig(tunnel="straight", seed=4, log=str(bag), log_format="ros2"))
    return r, bag, read_bag(bag)


def test_every_topic_is_a_standard_type_and_deserialises(flight):
    r, bag, (msgs, types, meta) = flight
    assert types == TOPICS  # (no /link/stats without --connect)
    for topic in TOPICS:
        assert msgs.get(topic), topic
    assert meta["storage_identifier"] == "mcap"
    assert all(t["topic_metadata"]["serialization_format"] == "cdr" for t in meta["topics_with_message_count"])
    tel = r.telemetry
    posed = np.all(np.isfinite(tel["p_true"]), axis=1) | np.all(np.isfinite(tel["p_est"]), axis=1)
    assert len(msgs["/telemetry"]) == len(tel["t_s"]) and len(msgs["/tf"]) == posed.sum() > 0.99 * len(posed)


def test_tf_poses_and_odometry_are_the_telemetry(flight):
    r, _, (msgs, _, _) = flight
    tel = r.telemetry
    truth = np.flatnonzero(np.all(np.isfinite(tel["p_true"]), axis=1))
    t_ns = np.array([t for t, _ in msgs["/tf"]])
    np.testing.assert_array_equal(t_ns, np.round(tel["t_s"][truth] * 1e9).astype(np.int64))
    for j in (0, len(t_ns) // 2, len(t_ns) - 1):
        k = truth[j]
        tf = msgs["/tf"][j][1].transforms[0]
        assert (tf.header.frame_id, tf.child_frame_id) == ("world", "body")
        tr = tf.transform.translation
        np.testing.assert_array_equal([tr.x, tr.y, tr.z], tel["p_true"][k])
        np.testing.assert_array_equal(quat_wxyz(tf.transform.rotation), tel["q_true"][k])
        pose = msgs["/vehicle/pose"][j][1].pose
        np.testing.assert_array_equal(quat_wxyz(pose.orientation), tel["q_true"][k])
    est_idx = np.flatnonzero(np.all(np.isfinite(tel["p_est"]), axis=1))
    for j, (_, odo) in enumerate(msgs["/vehicle/odometry"][::97]):
        i = est_idx[j * 97]
        assert odo.child_frame_id == "body"
        q = quat_wxyz(odo.pose.pose.orientation)
        np.testing.assert_array_equal(q, tel["q_est"][i])
        v_B = np.array([odo.twist.twist.linear.x, odo.twist.twist.linear.y, odo.twist.twist.linear.z])
        np.testing.assert_allclose(rot(q) @ v_B, tel["v_est"][i], atol=1e-12)  # twist in body, as REP 105


def test_telemetry_message_carries_the_recorded_values(flight):
    r, _, (msgs, _, _) = flight
    tel = r.telemetry
    i = len(tel["t_s"]) // 3
    m = msgs["/telemetry"][i][1]
    np.testing.assert_array_equal([m.f_hat_w.x, m.f_hat_w.y, m.f_hat_w.z], tel["f_hat_W"][i])
    np.testing.assert_array_equal(m.thrust_cmd_n, tel["thrust_cmd_N"][i])
    np.testing.assert_array_equal(m.rpm_cmd, tel["rpm_cmd"][i])
    assert m.clearance_m == tel["clearance_m"][i] and m.v_max_m_s == tel["v_max_m_s"][i]
    assert m.tracking_error_m == pytest.approx(np.linalg.norm(tel["p_true"][i] - tel["p_ref"][i]), abs=1e-15)
    assert m.speed_m_s == pytest.approx(np.linalg.norm(tel["v_true"][i]), abs=1e-15)
    assert m.fallback_controller == bool(tel["controller"][i])
    # perception (issue 18): the estimate's error against the truth and the estimator's figures
    assert m.odometry_error_m == pytest.approx(np.linalg.norm(tel["p_true"][i] - tel["p_est"][i]), abs=1e-15)
    assert m.degenerate_directions == int(tel["degenerate_directions"][i])
    assert np.isnan(m.position_std_max_m) == np.isnan(tel["position_std_max_m"][i])
    phases = {msg.phase for _, msg in msgs["/telemetry"]}
    assert {"takeoff", "traverse"} <= phases, phases


def test_map_plans_scene_events_and_provenance(flight):
    r, _, (msgs, _, meta) = flight
    _, cloud = msgs["/map/points"][-1]
    assert [f.name for f in cloud.fields] == ["x", "y", "z"] and cloud.point_step == 12
    pts = np.frombuffer(cloud.data.tobytes(), dtype="<f4").reshape(-1, 3)
    assert len(pts) == cloud.width > 100 and np.all(np.isfinite(pts))
    path = msgs["/planner/path"][0][1]
    assert len(path.poses) > 5 and path.header.frame_id == "world"
    world = msgs["/world/markers"][0][1].markers
    assert len(world) > 4 and all(m.type == 4 for m in world)  # LINE_STRIP rings and rails
    body = msgs["/vehicle/marker"][0][1].markers
    assert body[0].type == 3 and body[0].header.frame_id == "body" and body[0].frame_locked  # CYLINDER
    assert body[0].scale.x == pytest.approx(2 * 0.195)  # VehicleParams.collision_radius_m
    texts = [m.msg for _, m in msgs["/rosout"]]
    assert any("mission complete" in t or "landed" in t for t in texts), texts[-5:]
    custom = meta["custom_data"]
    assert custom["dapcf.provenance.seed"] == "4" and custom["dapcf.provenance.tunnel"] == "straight"
    assert yaml.safe_load(custom["dapcf.provenance.mission_yaml"])["seed"] == 4


def test_synthetic_drains_read_back_exactly(tmp_path):
    """Maps, plans, NaN telemetry fields and link statistics, written and read back."""
    bag = tmp_path / "b"
    log = Ros2Log(bag, {0: "idle"})
    pts = np.array([[0.05, -0.1, 1.25], [2.0, 0.0, -0.5]])
    log.write_maps([(1.5, pts)])
    log.write_plans([{"t_s": 0.75, "path_W": [[0.0, 0.0, 1.0], [0.5, 0.1, 1.0]], "via_points_W": []}])
    log.write_link([{"t_mono_s": 101.25, "loss": 0.0}], [(101.5, "link lost")], epoch_s=100.0)
    log.close()
    msgs, types, _ = read_bag(bag)
    assert types["/link/stats"] == "std_msgs/msg/String"
    t, cloud = msgs["/map/points"][0]
    assert t == 1_500_000_000
    np.testing.assert_array_equal(np.frombuffer(cloud.data.tobytes(), dtype="<f4").reshape(-1, 3),
                                  pts.astype(np.float32))
    t, path = msgs["/planner/path"][0]
    assert t == 750_000_000 and [p.pose.position.x for p in path.poses] == [0.0, 0.5]
    t, stats = msgs["/link/stats"][0]
    assert t == 1_250_000_000 and json.loads(stats.data)["t_s"] == 1.25
    assert msgs["/rosout"][0][1].msg == "link lost" and msgs["/rosout"][0][1].name == "dapcf.link"


def test_cli_writes_a_bag_folder_and_refuses_an_existing_one(tmp_path):
    bag = tmp_path / "flight-bag"
    bag.mkdir()
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--log-format", "ros2", "--log", str(bag), "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "exists" in out.stderr and out.stderr.count("\n") == 1
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--log-format", "ros2", "--log", str(bag),
                          "--report", str(tmp_path / "r.html")], capture_output=True, text=True)
    assert out.returncode == 2 and "--log-format mcap" in out.stderr


def test_a_flush_puts_everything_written_on_disk(tmp_path):
    """What a kill -9 right after a drain leaves: the bag's .mcap holds every message so far."""
    from dapcf.flightlog import read_log

    bag = tmp_path / "b"
    log = Ros2Log(bag, {0: "idle"})
    log.write_events([(0.1 * k, "supervisor", f"event {k}") for k in range(20)])
    log.write_maps([(0.5, np.zeros((3, 3)))])
    log.flush()
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes((bag / "b.mcap").read_bytes())
    cut = read_log(snapshot)
    assert not cut.complete
    topics = [cut.topic(m) for m in cut.messages]
    assert topics.count("/rosout") == 20 and topics.count("/map/points") == 1
    log.close()
