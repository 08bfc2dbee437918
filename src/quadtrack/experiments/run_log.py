"""Time-series log of a run: preallocated arrays, saved as ``log.npz`` and ``log.csv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.geometry import matrix_to_euler_zyx
from quadtrack.servo.ibvs_controller import IbvsOutput
from quadtrack.servo.states import LOST, TRACKING
from quadtrack.state import BaseState

#: name -> number of columns (1 for scalars)
CHANNELS_3 = ("ee", "target", "target_velocity", "v_T_hat", "e", "h_o", "h_t", "v_B", "v_B_cmd", "omega_B", "p_B")


class RunLog:
    """Arrays of one run, one row per servo step.

    Channels (all world frame unless named otherwise): ``t`` (s); ``ee``, ``target`` (m);
    ``target_velocity``, ``v_T_hat`` (m/s); ``e``, ``h_o``, ``h_t`` (camera frame); ``v_B``, ``v_B_cmd``
    (m/s); ``omega_B`` (rad/s, body frame); ``p_B`` (m); ``roll``, ``pitch`` (rad); ``q_arm`` (rad),
    ``q_arm_dot_cmd`` (rad/s); ``lost``, ``coasting`` (features missing, last command held),
    ``arm_active`` (0/1); ``state``: the behaviour, an index into ``servo.behaviours.BEHAVIOURS``;
    ``target_visible`` (0/1, ground truth for the metrics): the target was not hidden and all its
    feature points lay in front of the camera and inside the image.

    A full-dynamics run also records, through :meth:`record_state`, what a recording needs to show
    the run again (``quadtrack export``): the simulator's ``qpos``, ``qvel`` and ``mocap_pos`` (the
    target carrier) (ground truth, for the viewers only); the sensors as the controller reads them,
    ``imu_gyro`` (rad/s, body), ``imu_accel`` (m/s^2, body), ``imu_quat`` (w, x, y, z; NaN when the IMU
    gives no orientation) as the estimator last read them, ``q_legs``,
    ``dq_legs`` (12), ``dq_arm`` (dof), ``gripper_opening`` (m); the MPC's ground reaction forces ``grf``
    (N, world frame, 4 feet x 3) and its last update time ``mpc_ms`` (build + solve, ms); the detected
    feature ``pixels`` (points x 2, NaN when there was no detection).
    """

    def __init__(self, steps: int, dof: int):
        self.data: dict[str, np.ndarray] = {"t": np.zeros(steps), "roll": np.zeros(steps),
                                            "pitch": np.zeros(steps), "lost": np.zeros(steps),
                                            "coasting": np.zeros(steps),
                                            "arm_active": np.zeros(steps), "state": np.zeros(steps),
                                            "target_visible": np.ones(steps)}
        for name in CHANNELS_3:
            self.data[name] = np.zeros((steps, 3))
        self.data["q_arm"] = np.zeros((steps, dof))
        self.data["q_arm_dot_cmd"] = np.zeros((steps, dof))
        self.reasons: list[tuple[float, str]] = []

    def record(self, k: int, t: float, out: IbvsOutput, base: BaseState, q_arm: np.ndarray, ee: np.ndarray | None,
               target: np.ndarray, target_velocity: np.ndarray, p_B: np.ndarray, state: int | None = None,
               visible: bool = True) -> None:
        d = self.data
        d["target_visible"][k] = float(visible)
        d["state"][k] = (LOST if out.lost else TRACKING) if state is None else state
        d["t"][k] = t
        _, pitch, roll = matrix_to_euler_zyx(base.R_I_B)
        d["roll"][k], d["pitch"][k] = roll, pitch
        d["lost"][k] = float(out.lost)
        d["coasting"][k] = float(out.coasting)
        d["arm_active"][k] = float(out.command.arm_active)
        if ee is not None:
            d["ee"][k] = ee
        for name, value in (("target", target), ("target_velocity", target_velocity),
                            ("v_T_hat", out.v_T_hat_world), ("e", out.e), ("h_o", out.h_o), ("h_t", out.h_t),
                            ("v_B", base.v_B), ("v_B_cmd", out.command.v_B), ("omega_B", base.omega_B),
                            ("p_B", p_B)):
            d[name][k] = value
        d["q_arm"][k] = q_arm
        d["q_arm_dot_cmd"][k] = out.command.q_arm_dot
        self.note_reason(k, t, out.lost, out.reason)

    #: the channels of a row that the servo's side of a run computes (``record`` without the truth)
    SERVO_CHANNELS = ("t", "roll", "pitch", "lost", "coasting", "arm_active", "state", "v_T_hat", "e", "h_o", "h_t",
                      "v_B", "v_B_cmd", "omega_B", "p_B", "q_arm_dot_cmd")

    def record_row(self, k: int, values: dict, reason: str) -> None:
        """Row ``k`` from channel values computed elsewhere (another process's ``record``: the
        controller node's); ``reason``: the servo's loss reason at that row."""
        for name, value in values.items():
            self.data[name][k] = value
        self.note_reason(k, float(values["t"]), bool(values["lost"]), reason)

    def note_reason(self, k: int, t: float, lost: bool, reason: str) -> None:
        """One entry at the start of every loss episode, and whenever its reason changes."""
        starts = k == 0 or self.data["lost"][k - 1] < 0.5
        if lost and (starts or not self.reasons or self.reasons[-1][1] != reason):
            self.reasons.append((t, reason))

    def record_state(self, k: int, world, joints, imu, grf: np.ndarray, mpc_ms: float, pixels: np.ndarray | None,
                     n_points: int) -> None:
        """The state and sensor channels of row ``k`` (see the class docstring) from a ``MujocoWorld``;
        ``imu``: the reading the estimator last used (its ``quat`` None when the IMU reports no
        orientation: logged as NaN)."""
        d = world.data
        nan3 = np.full(3, np.nan)
        gyro, accel = (nan3, nan3) if imu is None else (imu.gyro, imu.accel)  # None: not read yet
        quat = np.full(4, np.nan) if imu is None or imu.quat is None else imu.quat
        px = np.full(2 * n_points, np.nan)
        if pixels is not None and np.shape(pixels) == (n_points, 2):  # a partial detection is no detection
            px = np.asarray(pixels, float).reshape(-1)
        for name, value in (("qpos", d.qpos), ("qvel", d.qvel), ("mocap_pos", d.mocap_pos.reshape(-1)),
                            ("imu_gyro", gyro), ("imu_accel", accel), ("imu_quat", quat),
                            ("q_legs", joints.q_legs), ("dq_legs", joints.dq_legs), ("dq_arm", joints.dq_arm),
                            ("gripper_opening", joints.gripper_opening), ("grf", np.reshape(grf, -1)),
                            ("mpc_ms", mpc_ms), ("pixels", px)):
            value = np.asarray(value, float)
            if name not in self.data:
                self.data[name] = np.zeros((len(self.data["t"]), *value.shape))
            self.data[name][k] = value

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows (a run that recorded fewer steps than it allocated)."""
        self.data = {k: v[:n] for k, v in self.data.items()}

    def save(self, out_dir: Path) -> None:
        np.savez_compressed(out_dir / "log.npz", **self.data)
        columns, header = [], []
        for name, arr in self.data.items():
            if arr.ndim == 1:
                columns.append(arr[:, None])
                header.append(name)
            else:
                columns.append(arr)
                header.extend(f"{name}_{i}" for i in range(arr.shape[1]))
        np.savetxt(out_dir / "log.csv", np.hstack(columns), delimiter=",", header=",".join(header),
                   comments="", fmt="%.6g")
