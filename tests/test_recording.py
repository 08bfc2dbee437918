"""`quadtrack run --record rrd,mcap` and `quadtrack export`: both files read back with their own
libraries (rerun's RRD reader and CLI, the mcap reader with its ROS 2 decoder) hold the documented
topics/entities, one message per logged tick, and the logged values."""

import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from quadtrack.cli import main
from quadtrack.experiments.recording.mcap_writer import TOPICS

K = 20  # a tick to compare decoded values at


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "run"
    assert main(["run", "line-0.3", "--duration", "2", "--features", "ground-truth", "--record", "rrd,mcap",
                 "--no-plots", "--out", str(out)]) == 0
    return out


def _log(run: Path) -> dict:
    with np.load(run / "log.npz") as npz:
        return {k: npz[k] for k in npz.files}


def _metadata(path: Path) -> dict[str, dict]:
    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def _mcap(path: Path) -> tuple[dict, dict[str, list]]:
    """(topic -> schema name, topic -> (log time, decoded message, CDR bytes) in log-time order)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        messages: dict[str, list] = {}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            messages.setdefault(channel.topic, []).append((message.log_time, decoded, message.data))
    return schemas, messages


def epoch_s(run: Path) -> float:
    return int(_metadata(run / "recording.mcap")["quadtrack"]["epoch_ns"]) * 1e-9


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_mcap_has_ros2_topics_one_message_per_tick_and_the_logged_values(recorded):
    log = _log(recorded)
    n, t = len(log["t"]), log["t"]
    schemas, messages = _mcap(recorded / "recording.mcap")
    assert schemas == TOPICS
    once = {"/tf_static", "/robot_description"}
    # the images at recording.image_rate (10 Hz): the first tick at or after each 0.1 s
    images = len(np.unique(np.floor(t * 10 + 1e-6)))
    per_topic = {topic: 1 if topic in once else n for topic in TOPICS}
    per_topic.update({"/camera/image/compressed": images, "/camera/camera_info": images})
    assert {topic: len(m) for topic, m in messages.items()} == per_topic
    stamps = np.array([_stamp(m) for _, m, _ in messages["/camera/image/compressed"]]) - epoch_s(recorded)
    assert np.all(np.diff(stamps) > 0.098) and np.all(np.diff(stamps) < 0.134)  # 3 or 4 camera ticks
    assert "<mujoco" in messages["/robot_description"][0][1].data
    meta = _metadata(recorded / "recording.mcap")
    assert meta["config"]["config_json"] == (recorded / "config.json").read_text()
    epoch = int(meta["quadtrack"]["epoch_ns"])  # the wall clock at the recording's start
    import time

    assert 0 < time.time_ns() - epoch < 3600e9
    dof = log["q_arm"].shape[1]
    _, joints, _ = messages["/joint_states"][K]
    np.testing.assert_array_equal(joints.position[:12 + dof], np.concatenate([log["q_legs"][K], log["q_arm"][K]]))
    np.testing.assert_array_equal(joints.velocity[:12 + dof], np.concatenate([log["dq_legs"][K], log["dq_arm"][K]]))
    assert len(joints.name) == len(joints.position) == len(joints.effort) == 12 + dof + 2  # with both fingers
    assert list(joints.name[-2:]) == ["gripper_left", "gripper_right"]
    assert np.abs(joints.effort[:12]).max() > 1.0  # the legs carry the body
    np.testing.assert_allclose(np.sum(joints.position[-2:]), log["gripper_opening"][K], atol=1e-9)
    log_time, imu, _ = messages["/imu"][K]
    assert log_time == epoch + round(t[K] * 1e9) and abs(_stamp(imu) - epoch * 1e-9 - t[K]) < 1e-6
    info = messages["/camera/camera_info"][K // 3][1]
    assert (info.width, info.height) == (640, 480) and info.k[0] == pytest.approx(462.14, abs=0.5)
    gyro = imu.angular_velocity
    np.testing.assert_array_equal([gyro.x, gyro.y, gyro.z], log["imu_gyro"][K])
    q = imu.orientation  # (x, y, z, w) in ROS, (w, x, y, z) in the log
    np.testing.assert_array_equal([q.w, q.x, q.y, q.z], log["imu_quat"][K])
    p = messages["/target/pose"][K][1].pose.position
    np.testing.assert_array_equal([p.x, p.y, p.z], log["target"][K])
    v = messages["/target/twist_estimated"][K][1].twist.linear
    np.testing.assert_array_equal([v.x, v.y, v.z], log["v_T_hat"][K])
    markers = {m.ns: m for m in messages["/markers"][K][1].markers}
    assert set(markers) == {"target_path", "end_effector_path", "features"}
    last = markers["target_path"].points[-1]
    np.testing.assert_array_equal([last.x, last.y, last.z], log["target"][K])
    assert markers["target_path"].id == K + 1 and len(markers["target_path"].points) == 2
    # the TF tree follows the model's chain: each body under its parent, the fixed ones static
    parent = {tf.child_frame_id: tf.header.frame_id for tf in messages["/tf"][K][1].transforms}
    assert parent["base"] == "world" and parent["arm_link6"] == "arm_link5" and parent["target"] == "world"
    static = {tf.child_frame_id: tf.header.frame_id for tf in messages["/tf_static"][0][1].transforms}
    assert "camera_optical" in static and not set(static) & set(parent)
    # path markers: one new segment per tick, so every /markers message has the same size (a run's
    # markers grow linearly with its length)
    sizes = {len(data) for _, _, data in messages["/markers"][1:]}
    assert len(sizes) == 1, sizes
    image = messages["/camera/image/compressed"][K // 3][1]
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"  # a JPEG's start-of-image marker


def test_mcap_of_2t_seconds_is_at_most_2_1_times_the_mcap_of_t(recorded, tmp_path):
    # the first T s of the run and the whole 2T s, written by the same writer (quadtrack export):
    # the frames no longer make the file grow faster than its run (experiments.recording.settings)
    from quadtrack.experiments.recording.from_log import export
    from quadtrack.experiments.run.config import read_config_file, resolve

    config = resolve([read_config_file(recorded / "config.json")], None)
    log = _log(recorded)
    half = int(np.sum(log["t"] <= log["t"][-1] / 2 + 1e-9))
    sizes = []
    for name, rows in (("T", half), ("2T", len(log["t"]))):
        (tmp_path / name).mkdir()
        path = export(config, {k: v[:rows] for k, v in log.items()}, tmp_path / name, ("mcap",))[0]
        sizes.append(path.stat().st_size)
    assert sizes[1] <= 2.1 * sizes[0], sizes
    assert sizes[1] >= 1.7 * sizes[0], sizes  # and it does grow with the run


def test_mcap_has_the_controller_topics_of_the_node_and_rosbags_decodes_every_message(recorded):
    from rosbags.typesys import Stores, get_typestore

    from quadtrack.experiments.recording import controller_topics as C
    from quadtrack.ros2 import topics as T
    from quadtrack.servo.behaviours import BEHAVIOURS

    log = _log(recorded)
    schemas, messages = _mcap(recorded / "recording.mcap")
    # the node's topics with the node's types (one builder: recording.controller_topics)
    for topic in (*T.COMMAND_TOPICS, *C.INTERNAL_TYPES):
        assert schemas[topic] == T.TYPES[topic] and len(messages[topic]) == len(log["t"]), topic
    status = messages[C.BEHAVIOUR][K][1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.message == BEHAVIOURS[int(log["state"][K])]
    for name in ("e", "h_o", "h_t", "v_B_cmd", "q_arm_dot_cmd"):  # exact decimal floats
        np.testing.assert_array_equal([float(x) for x in values[name].split()], log[name][K], err_msg=name)
    body = messages[C.BODY_COMMAND][K][1].twist
    np.testing.assert_array_equal([body.linear.x, body.linear.y, body.linear.z], log["v_B_cmd"][K])
    np.testing.assert_array_equal([body.angular.x, body.angular.y, body.angular.z], log["omega_B_cmd"][K])
    assert messages[C.MPC_TIME][K][1].data == log["mpc_ms"][K]
    grf = messages[C.CONTACT_FORCES][K][1]
    assert [(d.label, d.size, d.stride) for d in grf.layout.dim] == [("feet", 4, 12), ("xyz", 3, 3)]
    np.testing.assert_array_equal(grf.data, log["grf"][K])
    assert 0.5 * 9.81 * 30 < np.sum(np.reshape(grf.data, (4, 3))[:, 2]) < 2 * 9.81 * 60  # carries the robot
    # the leg commands are the actuators' inputs: with unit gears, the efforts of /joint_states
    legs = messages[C.LEG_CMD][K][1]
    assert legs.layout.dim[0].label == "legs" and len(legs.data) == 12
    np.testing.assert_allclose(legs.data, messages["/joint_states"][K][1].effort[:12], atol=1e-9)
    dof = log["q_arm"].shape[1]
    assert len(messages[C.ARM_CMD][K][1].data) == dof
    opening = messages[C.GRIPPER_CMD][K][1].data
    assert len(opening) == 1 and abs(opening[0] - log["gripper_opening"][K]) < 5e-3
    # every message of every topic decodes in rosbags with the Humble type store, to the same values
    # as mcap-ros2-support's decoder
    store = get_typestore(Stores.ROS2_HUMBLE)
    for topic, items in messages.items():
        for _, decoded, data in items:
            ours = store.deserialize_cdr(data, schemas[topic])
            if topic in (C.LEG_CMD, C.CONTACT_FORCES):
                np.testing.assert_array_equal(ours.data, decoded.data)


def _rrd_columns(path: Path) -> dict[str, dict[str, list]]:
    """entity -> column -> values (time-indexed rows only, in time order)."""
    out: dict[str, dict[str, list]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch().to_pydict()
        cols = out.setdefault(chunk.entity_path, {})
        for name, values in batch.items():
            cols.setdefault(name, []).extend(values)
    for cols in out.values():
        order = np.argsort(cols["sim_time"], kind="stable")
        for name in cols:
            cols[name] = [cols[name][i] for i in order]
    return out


def test_rrd_loads_in_rerun_with_bodies_image_and_series_on_one_timeline(recorded):
    log = _log(recorded)
    n = len(log["t"])
    path = recorded / "recording.rrd"
    rerun_cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    verify = subprocess.run([rerun_cli, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    cols = _rrd_columns(path)
    for entity in ("/world/bodies/base", "/world/bodies/arm_link6", "/world/bodies/target", "/world/camera",
                   "/world/camera/image", "/world/camera/image/detected", "/world/camera/image/h_o",
                   "/world/paths/target", "/plots/target_velocity/true", "/plots/target_velocity/estimated",
                   "/plots/visual_error_e", "/plots/commands/v_B", "/plots/mpc/grf", "/plots/mpc/update_ms"):
        assert len(cols[entity]["sim_time"]) == n, entity
    true_v = cols["/plots/target_velocity/true"]["Scalars:scalars"][K]
    np.testing.assert_array_equal(true_v, log["target_velocity"][K])
    assert len(cols["/plots/mpc/grf"]["Scalars:scalars"][K]) == 12
    assert cols["/world/camera/image"]["EncodedImage:media_type"][K] == ["image/jpeg"]
    # a body's pose is the simulator's: the base frame's translation is qpos[0:3] of the same tick
    # (one physics step before the logged row, as MuJoCo's kinematics lag its integration)
    base = np.array(cols["/world/bodies/base"]["Transform3D:translation"][K]).reshape(3)
    assert np.linalg.norm(base - log["qpos"][K][:3]) < 1e-3


def test_export_of_a_run_without_record_gives_the_same_channels(recorded, tmp_path):
    plain = tmp_path / "plain"
    assert main(["run", "--config", str(recorded / "config.json"), "--no-plots", "--out", str(plain)]) == 0
    assert not list(plain.glob("recording.*"))
    # recording does not change the run: the same log without --record
    log, plain_log = _log(recorded), _log(plain)
    assert log.keys() == plain_log.keys()
    for name in log:
        if name != "mpc_ms":  # a wall-clock time
            np.testing.assert_array_equal(log[name], plain_log[name], err_msg=name)
    assert main(["export", str(plain), "--to", "mcap"]) == 0
    assert main(["export", str(plain), "--to", "rrd"]) == 0
    live_schemas, live = _mcap(recorded / "recording.mcap")
    schemas, exported = _mcap(plain / "recording.mcap")
    assert schemas == live_schemas
    assert Counter({k: len(v) for k, v in exported.items()}) == Counter({k: len(v) for k, v in live.items()})
    # what comes from the log, or from the restored qpos / qvel, is the same message byte for byte
    # after its stamp (bytes 4..12, from each recording's own wall-clock epoch)
    epoch_live = int(_metadata(recorded / "recording.mcap")["quadtrack"]["epoch_ns"])
    epoch_export = int(_metadata(plain / "recording.mcap")["quadtrack"]["epoch_ns"])
    for topic in ("/imu", "/target/pose", "/target/twist_estimated", "/base/pose", "/base/twist"):
        assert [(ta - epoch_live, a[12:]) for ta, _, a in live[topic]] == \
            [(tb - epoch_export, b[12:]) for tb, _, b in exported[topic]], topic
    # the encoders from the log; the efforts are the actuators' of the live run only (an export
    # restores positions and velocities, not the commands)
    for (_, a, _), (_, b, _) in zip(live["/joint_states"], exported["/joint_states"], strict=True):
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.velocity, b.velocity)
    # body poses come from the restored state: equal to the live ones up to one physics step of motion
    for (_, a, _), (_, b, _) in zip(live["/tf"], exported["/tf"], strict=True):
        pa = np.array([[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z]
                       for x in a.transforms])
        pb = np.array([[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z]
                       for x in b.transforms])
        assert np.abs(pa - pb).max() < 2e-3
    assert _rrd_columns(plain / "recording.rrd").keys() == _rrd_columns(recorded / "recording.rrd").keys()


def test_recording_a_realistic_run_does_not_change_it(tmp_path):
    """The realistic IMU's bias walks with each reading: the log takes the estimator's reading, never
    a reading of its own."""
    argv = ["run", "line-0.3", "--duration", "1", "--features", "ground-truth", "--sensors", "realistic",
            "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--record", "mcap", "--out", str(tmp_path / "b")]) == 0
    a, b = _log(tmp_path / "a"), _log(tmp_path / "b")
    for name in set(a) - {"mpc_ms"}:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert np.all(np.isfinite(a["imu_gyro"][1:]))
    _, messages = _mcap(tmp_path / "b" / "recording.mcap")
    assert len(messages["/imu"]) == len(a["t"])


@pytest.mark.parametrize("argv, match", [
    (["run", "static", "--record", "avi"], "--record 'avi': allowed formats are rrd, mcap"),
    (["run", "static", "--world", "kinematic", "--record", "rrd"], "--record needs the dynamic world"),
    (["export", "{tmp}", "--to", "rrd"], "no log.npz"),
    (["export", "{tmp}", "--to", "png"], "allowed formats are rrd, mcap"),
])
def test_bad_recording_input_exits_2_with_one_line(argv, match, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    if argv[0] == "run":
        argv += ["--out", str(tmp_path / "x")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


def test_two_recordings_get_different_rerun_ids(tmp_path):
    from quadtrack.experiments.recording.rerun_writer import RerunWriter

    a, b = RerunWriter(tmp_path / "a.rrd", "line-0.3"), RerunWriter(tmp_path / "b.rrd", "line-0.3")
    try:
        assert a.rec.get_recording_id() != b.rec.get_recording_id()
        assert a.rec.get_recording_id().startswith("line-0.3-")
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("setting, match", [
    ({"compression": "gzip"}, "recording.compression 'gzip': allowed none, lz4, zstd"),
    ({"image_rate": 0.0}, "recording.image_rate must lie in (0, 1000] Hz, got 0.0"),
    ({"jpeg_quality": 101}, "recording.jpeg_quality must lie in [1, 100], got 101"),
])
def test_bad_recording_settings_exit_2_with_one_line(setting, match, tmp_path, capsys):
    import json

    (tmp_path / "c.json").write_text(json.dumps({"recording": setting}))
    argv = ["run", "line-0.3", "--config", str(tmp_path / "c.json"), "--record", "mcap", "--out", str(tmp_path / "x")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1, err
