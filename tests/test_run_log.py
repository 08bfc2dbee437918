"""A run log streamed to disk in chunks writes the same ``log.npz`` and ``log.csv`` as one held in
memory, keeps the current and previous rows readable while it runs, and leaves no spool behind."""

from types import SimpleNamespace

import numpy as np
import pytest

from quadtrack.experiments.measure.log_spool import NpzChannels
from quadtrack.experiments.measure.run_log import RunLog

DOF = 6


def _tick(rng, k):
    """A servo output, base state and the simulator/sensor objects of one tick (random values; the
    target lost on a pattern that crosses chunk boundaries, with a change of reason)."""
    lost = (k % 7) in (3, 4, 5)
    command = SimpleNamespace(arm_active=bool(k % 2), v_B=rng.normal(size=3), omega_B=rng.normal(size=3),
                              q_arm_dot=rng.normal(size=DOF))
    out = SimpleNamespace(lost=lost, coasting=k % 5 == 0, command=command, v_T_hat_world=rng.normal(size=3),
                          e=rng.normal(size=3), h_o=rng.normal(size=3), h_t=rng.normal(size=3),
                          reason="occluded" if k % 7 == 3 else "out of view")
    angle = rng.normal(scale=0.1)
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    base = SimpleNamespace(R_I_B=R, v_B=rng.normal(size=3), omega_B=rng.normal(size=3))
    world = SimpleNamespace(data=SimpleNamespace(qpos=rng.normal(size=26), qvel=rng.normal(size=25),
                                                 mocap_pos=rng.normal(size=(1, 3)), ctrl=rng.normal(size=20)))
    joints = SimpleNamespace(q_legs=rng.normal(size=12), dq_legs=rng.normal(size=12), dq_arm=rng.normal(size=DOF),
                             gripper_opening=rng.uniform())
    imu = SimpleNamespace(gyro=rng.normal(size=3), accel=rng.normal(size=3), quat=None if k % 4 else np.ones(4))
    return out, base, world, joints, imu


def _fill(log: RunLog, n: int, seed: int = 5, seen=None) -> None:
    rng = np.random.default_rng(seed)
    for k in range(n):
        out, base, world, joints, imu = _tick(rng, k)
        log.record(k, t=k / 30, out=out, base=base, q_arm=rng.normal(size=DOF), ee=None if k == 2 else rng.normal(
            size=3), target=rng.normal(size=3), target_velocity=rng.normal(size=3), p_B=rng.normal(size=3),
            visible=k % 3 != 0)
        log.record_state(k, world, joints, imu, rng.normal(size=12), float(k), rng.normal(size=(4, 2)), 4)
        if seen is not None:  # what a recording reads at this tick: this row and the one before
            rows = log.window()
            seen.append((rows["t"][k].copy(), rows["qpos"][k].copy(), rows["t"][k - 1].copy() if k else None))
            assert rows["q_arm"].shape == (k + 1, DOF) and log.recorded == k + 1


@pytest.mark.parametrize("chunk", [1, 4, 7, 64])
def test_a_streamed_log_writes_the_same_files_as_one_in_memory(tmp_path, chunk):
    n, stop = 23, 20  # allocated, recorded (a run that ended early)
    whole, streamed = RunLog(n, DOF), RunLog(n, DOF, spool=tmp_path / "s" / ".log-spool", chunk=chunk)
    seen = []
    _fill(whole, stop)
    _fill(streamed, stop, seen=seen)
    whole.truncate(stop)
    streamed.truncate(stop)
    (tmp_path / "w").mkdir()
    whole.save(tmp_path / "w")
    streamed.save(tmp_path / "s")
    assert (tmp_path / "s" / "log.csv").read_bytes() == (tmp_path / "w" / "log.csv").read_bytes()
    a, b = np.load(tmp_path / "w" / "log.npz"), np.load(tmp_path / "s" / "log.npz")
    assert a.files == b.files and len(a.files) == 36  # with omega_B_cmd and ctrl
    for name in a.files:
        assert a[name].shape == b[name].shape and a[name].tobytes() == b[name].tobytes(), name
    assert streamed.reasons == whole.reasons and len(whole.reasons) > 3
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["log.csv", "log.npz"]  # no spool left
    # while it ran, the current row and the one before it were readable, as the log has them
    for k, (t, qpos, t_before) in enumerate(seen):
        assert t == a["t"][k] and np.array_equal(qpos, a["qpos"][k])
        assert t_before is None or t_before == a["t"][k - 1]
    # after saving, the channels are read back from log.npz
    assert isinstance(streamed.data, NpzChannels) and np.array_equal(streamed.data["ee"], a["ee"])


def test_rows_streamed_to_disk_are_not_read_by_mistake(tmp_path):
    log = RunLog(10, DOF, spool=tmp_path / ".log-spool", chunk=3)
    _fill(log, 8)
    with pytest.raises(IndexError, match="streamed to disk"):
        log.row("t", 1)
