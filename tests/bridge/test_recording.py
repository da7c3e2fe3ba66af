"""MCAP recordings of runs and offline planning from them: a simulated run's file read back on
every channel (by our reader and by mcap's own), `tamp replan` reproducing each of the runtime's
plans byte for byte, and clear
errors for killed, truncated and incomplete logs."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from bridge.recording import RunRecording, cloud_arrays, matrix, planar, read_log
from bridge.replan import replan
from bridge.schema import decode_cloud, encode_odometry
from tamp.errors import LogError
from tests.bridge.ros2_bag import write_bag
from tests.conftest import BUDGET, ROOT, SAFETY_S

SCENE_A = ROOT / "configs/scenes/a.yaml"


# -- a simulated run ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_a(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "a.mcap"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "simulate",
            str(SCENE_A),
            "--record",
            str(path),
            "--max-expansions",
            str(BUDGET),
            "--time-limit",
            str(SAFETY_S),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    return r, path


@pytest.mark.slow
def test_simulate_grasps_the_target_and_records_every_channel(run_a):
    r, path = run_a
    assert r.returncode == 0, r.stdout + r.stderr
    assert "grasped the target" in r.stdout and "target found" in r.stdout and str(path) in r.stdout
    log = read_log(path)
    assert log.truncated is None
    expected = {
        "/odom",
        "/joint_states",
        "/head/points",
        "/wrist/points",
        "/tf",
        "/tf_static",
        "/tamp/config",
        "/tamp/commands",
        "/tamp/status",
        "/tamp/events",
        "/tamp/plan",
        "/tamp/plan_request",
        "/tamp/view",
        "/tamp/world",
        "/foxglove/tf",
        "/foxglove/scene",
        "/foxglove/points",
    }
    assert expected <= set(log.messages)
    decoded = {
        t: [log.decode(m) for m in ms] for t, ms in log.messages.items()
    }  # every message of every channel decodes
    # mcap's own reader, through the file's summary and index, sees the same messages.
    with open(path, "rb") as f:
        theirs = [(ch.topic, msg.log_time) for _, ch, msg in make_reader(f).iter_messages()]
    with open(path, "rb") as f:  # and its ROS 2 decoder reads the ROS channels from their message definitions
        ros = [
            m
            for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/odom", "/tf", "/head/points"]
            )
        ]
    assert len(ros) == len(log.topic("/odom")) + len(log.topic("/tf")) + len(log.topic("/head/points"))
    ours = sorted((t, m.log_time_ns) for t, ms in log.messages.items() for m in ms)
    assert sorted(theirs) == ours
    # The streams are the driver's bytes as received: the clouds decode with our wire decoder too.
    for m in log.topic("/head/points"):
        stamp, frame, points, rgb = decode_cloud(m.data)
        assert stamp == m.log_time_ns and frame == "head_camera_optical"
        p2, c2 = cloud_arrays(log.decode(m))
        assert np.array_equal(points, p2, equal_nan=True) and np.array_equal(rgb, c2)
    # One view per world model, one /tf per view with the base the runtime placed the cloud at.
    views = decoded["/tamp/view"]
    assert len(views) == len(decoded["/tamp/world"]) == len(decoded["/tf"]) == len(decoded["/foxglove/scene"])
    for v, tf in zip(views, decoded["/tf"]):
        t = tf.transforms[0]
        assert (t.header.frame_id, t.child_frame_id) == ("world", "base_link")
        pose = planar(
            matrix(
                (t.transform.translation.x, t.transform.translation.y, 0.0),
                (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w),
            )
        )
        assert (
            math.hypot(pose.x_m - v["base"][0], pose.y_m - v["base"][1]) < 1e-9
            and abs((pose.yaw_deg - v["base"][2] + 180) % 360 - 180) < 1e-6
        )
    assert decoded["/tamp/status"][-1]["phase"] == "done"
    assert all(c["reply"] is not None and c["reply"]["ok"] for c in decoded["/tamp/commands"])
    # Each arm command says which motion of which action it is: the target's grasp ends the run.
    motions = [c["request"]["motion"] for c in decoded["/tamp/commands"] if c["key"].endswith("arm/execute")]
    assert motions and motions[-1] == "grasp the target: home" and all(": " in m for m in motions)
    assert len(decoded["/tamp/plan"]) == len(decoded["/tamp/plan_request"]) >= 2
    config = decoded["/tamp/config"][0]
    assert config["format"] == "tamp-run/1" and config["scene"]["name"] == "a"
    assert config["options"]["plan"]["seed"] == 0  # the runtime's options, the search's under "plan"
    assert "head_camera" in config["robot_file"]["text"]  # the resolved robot config travels with the run
    stamps = [m.log_time_ns for m in log.topic("/odom")]
    assert stamps == sorted(stamps) and stamps[-1] > 0  # simulated time advances
    assert decoded["/foxglove/points"][0]["point_stride"] == 16 and decoded["/foxglove/scene"][0]["entities"]


@pytest.mark.slow
def test_replan_reproduces_every_plan_of_the_run_byte_for_byte(run_a):
    r, path = run_a
    log = read_log(path)
    recorded = [m.data.decode() for m in log.topic("/tamp/plan")]
    for k, m in enumerate(log.topic("/tamp/plan_request")):
        result = replan(path, at_s=m.log_time_ns / 1e9)
        assert result.plan.to_json(timing=False) == recorded[k], f"plan {k}"
        assert result.matches
    # The command: the first plan's JSON on stdout, identical to the one the runtime published.
    cli = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "replan", str(path), "--json", "-", "--no-timing"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert cli.returncode == 0, cli.stderr
    assert cli.stdout == recorded[0] and "byte for byte" in cli.stderr
    # Another planner from the same views is a different plan, and says so.
    other = replan(path, overrides={"planner": "greedy"})
    assert json.loads(other.plan.to_json())["planner"] == "greedy" and other.matches is False


@pytest.mark.slow
def test_the_run_converts_to_a_rerun_recording(run_a, tmp_path):
    from rerun.chunk import RrdReader

    from bridge.viz import write_run_rrd

    _, path = run_a
    rrd = tmp_path / "run.rrd"
    write_run_rrd(rrd, read_log(path))
    entities = {str(c.entity_path) for c in RrdReader(str(rrd)).store().stream().to_chunks()}
    assert {"/run/head_points", "/run/robot", "/run/boards", "/events", "/plan"} <= entities
    assert any(e.startswith("/run/objects/") for e in entities)


# -- killed and truncated files -------------------------------------------------------------------

_WRITER = """
import sys, time
import numpy as np
from bridge.recording import RunRecording
from bridge.schema import encode_cloud
rec = RunRecording(sys.argv[1])
rec.config({"options": {}, "scene": {}, "robot": "ario"})
for k in range(int(sys.argv[2])):
    pts = np.full((480, 640, 3), float(k), dtype=np.float32)
    cloud = encode_cloud(k, "head_camera_optical", pts, np.zeros((480, 640, 3), np.uint8))
    rec.ros("/head/points", "sensor_msgs/msg/PointCloud2", cloud, k)
print("written", flush=True)
time.sleep(60)
"""


def test_a_killed_recorder_leaves_every_complete_chunk_readable(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(path), "6"], stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    try:
        assert proc.stdout.readline().strip() == "written"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    log = read_log(path)
    assert log.truncated is not None  # no footer: the writer never finished
    clouds = log.topic("/head/points")
    # A cloud (4.9 MB) fills a chunk by itself: every cloud but possibly the last is on disk.
    assert len(clouds) >= 5
    for k, m in enumerate(clouds):
        assert decode_cloud(m.data)[0] == k and float(decode_cloud(m.data)[2][0, 0, 0]) == k


def test_a_file_cut_in_a_chunk_reads_the_chunks_before_it(tmp_path):
    full = tmp_path / "full.mcap"
    rec = RunRecording(full, chunk_bytes=100_000)
    rng = np.random.default_rng(0)
    for k in range(40):
        rec.ros("/odom", "nav_msgs/msg/Odometry", encode_odometry(k * 10**8, 0.01 * k, 0.0, 0.0), k * 10**8)
        rec.json(
            "/tamp/status", "tamp.Status", {"phase": "act", "k": k, "pad": rng.bytes(30_000).hex()}, k * 10**8
        )  # incompressible
    rec.close()
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    whole, part = read_log(full), read_log(cut)
    assert whole.truncated is None and part.truncated is not None
    n = len(part.topic("/tamp/status"))
    assert 0 < n < 40
    assert [m.data for m in part.topic("/tamp/status")] == [m.data for m in whole.topic("/tamp/status")[:n]]
    (tmp_path / "short.mcap").write_bytes(data[:10])
    with pytest.raises(LogError, match="short.mcap: is not a readable MCAP file"):
        read_log(tmp_path / "short.mcap")


# -- ROS 2 bags ---------------------------------------------------------------------------------------


@pytest.mark.slow
def test_bad_logs_get_one_clear_error(tmp_path):
    bag = tmp_path / "no-clouds.mcap"
    write_bag(bag, [0], with_tf=False, clouds=False)
    r = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "replan", str(bag), "--scene", str(SCENE_A)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 2
    assert (
        "no-clouds.mcap: no point clouds on /head/points" in r.stderr
        and "/odom (1 x nav_msgs/msg/Odometry)" in r.stderr
    )
    r = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "replan", str(bag)], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert r.returncode == 2 and "pass --scene" in r.stderr
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    r = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "replan", str(tmp_path / "junk.mcap")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 2 and "junk.mcap: is not a readable MCAP file" in r.stderr
    assert r.stderr.count("error:") == 1 and "Traceback" not in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "replan", str(bag), "--reach", "exact"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert (
        r.returncode == 2
        and "--reach" in r.stderr
        and "must be corridor or coal" in r.stderr
        and "Traceback" not in r.stderr
    )


def test_recording_round_trips_every_kind_of_message(tmp_path):
    path = tmp_path / "r.mcap"
    rec = RunRecording(path)
    rec.config({"options": {"seed": 3}, "scene": {"name": "x"}, "robot": "ario"})
    odom = encode_odometry(5 * 10**9, 0.25, -0.5, 0.3)
    rec.ros("/odom", "nav_msgs/msg/Odometry", odom, 5 * 10**9)
    rec.tf(6 * 10**9, [("world", "base_link", matrix((0.25, -0.5, 0.0), (0.0, 0.0, math.sin(0.15), math.cos(0.15))))])
    rec.json("/tamp/status", "tamp.Status", {"phase": "plan"}, 7 * 10**9)
    rec.json("/tamp/plan", "tamp.Plan", '{"format":"tamp-plan/1"}', 8 * 10**9)
    rec.close()
    log = read_log(path)
    o = log.decode(log.topic("/odom")[0])
    assert log.topic("/odom")[0].data == odom and (o.pose.pose.position.x, o.pose.pose.position.y) == (0.25, -0.5)
    t = log.decode(log.topic("/tf")[0]).transforms[0]
    assert (
        abs(
            planar(
                matrix(
                    (t.transform.translation.x, 0, 0),
                    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w),
                )
            ).yaw_deg
            - math.degrees(0.3)
        )
        < 1e-9
    )
    assert log.decode(log.topic("/tamp/status")[0]) == {"phase": "plan"}
    assert log.topic("/tamp/plan")[0].data == b'{"format":"tamp-plan/1"}'
    assert log.decode(log.topic("/tamp/config")[0])["options"] == {"seed": 3}
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert json.loads(next(reader.iter_metadata()).metadata["options"]) == {"seed": 3}
        assert {s.name for s in reader.get_summary().schemas.values()} >= {
            "nav_msgs/msg/Odometry",
            "tf2_msgs/msg/TFMessage",
            "tamp.Status",
        }


@pytest.mark.parametrize("name", ["c", "g"])
def test_foxglove_scene_update_draws_every_shape(name):
    """Cylinders and boxes as primitives of their size; prisms as closed triangle meshes whose
    volume (divergence theorem) is footprint area x height."""
    from bridge import foxglove
    from tamp.geometry import Box, Cylinder, footprint_polygon
    from tamp.world import load_scene

    scene = load_scene(ROOT / "configs/scenes" / f"{name}.yaml")
    msg = json.loads(json.dumps(foxglove.scene_update(7, scene, [(np.zeros(3), np.ones(3))], target_seen=True)))
    by_id = {e["id"]: e for e in msg["entities"]}
    for o in scene.objects:
        e = by_id[o.id]
        if isinstance(o.shape, Cylinder):
            assert e["cylinders"][0]["size"]["x"] == pytest.approx(2 * o.shape.radius_m)
        elif isinstance(o.shape, Box):
            size = e["cubes"][0]["size"]
            assert (size["x"], size["y"], size["z"]) == pytest.approx(o.shape.size_m)
        else:
            tri = e["triangles"][0]
            pts = np.array([[p["x"], p["y"], p["z"]] for p in tri["points"]])
            idx = np.array(tri["indices"]).reshape(-1, 3)
            volume = sum(np.dot(pts[a], np.cross(pts[b], pts[c])) for a, b, c in idx) / 6
            poly = footprint_polygon(o.shape, o.pose)
            area = 0.5 * abs(np.dot(poly[:, 0], np.roll(poly[:, 1], 1)) - np.dot(poly[:, 1], np.roll(poly[:, 0], 1)))
            assert volume == pytest.approx(area * o.shape.height_m, rel=1e-6)  # closed and outward-facing
    assert "target" in by_id and msg["deletions"][0]["type"] == 1


def test_a_log_from_another_checkout_replans_with_the_robot_file_as_recorded(tmp_path):
    # The robot file's path in the log is gone (another machine) or holds other text (edited
    # since): the template is built from the recorded text, the URDF from the shipped robots.
    import yaml

    from bridge.recording import RunLog
    from bridge.replan import _recorded_template

    shipped = ROOT / "configs/robots/ario.yaml"
    scene = yaml.safe_load(SCENE_A.read_text())
    robot = yaml.safe_load(shipped.read_text())
    robot["arm"]["reach_max_m"] = 0.8
    for path in (tmp_path / "gone" / "ario.yaml", shipped):
        config = {
            "scene": dict(scene, robot=str(path)),
            "robot_file": {"path": str(path), "text": yaml.safe_dump(robot)},
        }
        template, notes = _recorded_template(RunLog(tmp_path / "x.mcap"), config)
        assert (
            template.robot.arm.reach_max_m == 0.8
            and template.robot.urdf_path == (ROOT / "configs/robots/ario.urdf").resolve()
        )
        assert notes and "as recorded" in notes[0]
    # The recorded text still at its path: read from there, nothing to say.
    config = {
        "scene": dict(scene, robot=str(shipped)),
        "robot_file": {"path": str(shipped), "text": shipped.read_text()},
    }
    template, notes = _recorded_template(RunLog(tmp_path / "x.mcap"), config)
    assert template.robot.arm.reach_max_m == yaml.safe_load(shipped.read_text())["arm"]["reach_max_m"] and notes == ()


def test_each_view_gets_the_cloud_it_perceived_among_clouds_with_one_stamp(tmp_path):
    """Captures without motion between them share a stamp and a view may perceive a cloud again:
    views take the cloud whose digest they recorded (c-3 of the closed-loop benchmark: views 3 and
    4 perceived one cloud, 5 and 6 the next two, and a fourth went unused; in stream order view 4
    took view 5's cloud and `tamp replan` planned from the wrong world)."""
    from bridge.recording import cloud_digest, view_clouds
    from bridge.schema import encode_cloud

    path = tmp_path / "r.mcap"
    rec = RunRecording(path)
    rng = np.random.default_rng(0)
    clouds = [rng.normal(size=(2, 3, 3)).astype(np.float32) for _ in range(4)]
    rgb = np.zeros((2, 3, 3), dtype=np.uint8)
    for points in clouds:
        rec.ros("/head/points", "sensor_msgs/msg/PointCloud2", encode_cloud(7, "head_camera_optical", points, rgb), 7)
    rec.close()
    log = read_log(path)
    used = [0, 0, 1, 2]
    views = [{"stamp_ns": 7, "cloud_sha1": cloud_digest(clouds[k])} for k in used]
    got = view_clouds(log, views)
    assert [log.topic("/head/points").index(m) for m in got] == used
    # Without digests (recordings that lack them), the clouds of a stamp are taken in stream order.
    plain = view_clouds(log, [{"stamp_ns": 7}] * 3)
    assert [log.topic("/head/points").index(m) for m in plain] == [0, 1, 2]
    assert view_clouds(log, [{"stamp_ns": 8, "cloud_sha1": cloud_digest(clouds[0])}]) == [None]


@pytest.mark.slow
def test_a_run_given_candidates_beside_the_cell_in_memory_replans_with_them(tmp_path):
    # A caller (the closed-loop benchmark) gives the runtime a robot whose planning differs from
    # the robot file on disk: the recording keeps what the run planned with, and `tamp replan`
    # makes every plan again byte for byte from the run's five candidates, not the file's three.
    import zenoh

    from bridge.config import free_port, loopback
    from bridge.driver_client import sim_driver_argv
    from bridge.runtime import Runtime, RuntimeOptions
    from bridge.schema import Keys
    from tamp.planner import PlanOptions
    from tamp.world import load_scene
    from tests.conftest import stop_process

    keys, port, path = Keys(), free_port(), tmp_path / "side.mcap"
    scene = load_scene(SCENE_A).with_side_poses(0.2)
    proc = subprocess.Popen(sim_driver_argv(SCENE_A, 50.0, port), stderr=subprocess.DEVNULL)
    try:
        with zenoh.open(loopback(connect_port=port)) as session:
            recording = RunRecording(path)
            try:
                options = RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET), driver_wait_s=30.0)
                report = Runtime(session, keys, scene, options, recording=recording).run()
            finally:
                recording.close()
    finally:
        stop_process(proc)
    assert report.success, "\n".join(report.events)
    log = read_log(path)
    recorded = [m.data.decode() for m in log.topic("/tamp/plan")]
    assert recorded
    for k in range(len(recorded)):
        result = replan(path, plan_index=k)
        assert len(result.problem.robot_poses.poses) == 5
        assert result.matches, f"plan {k}"
        assert any("side_pose_offset_m" in n for n in result.notes)
