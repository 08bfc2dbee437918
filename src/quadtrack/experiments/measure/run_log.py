"""Time-series log of a run, saved as ``log.npz`` and ``log.csv``: preallocated arrays, or (with a
spool folder) one chunk of rows in memory at a time, streamed to disk (``experiments.log_spool``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from quadtrack.experiments.measure.log_spool import CHUNK_ROWS, NpzChannels, Spool
from quadtrack.geometry import matrix_to_euler_zyx
from quadtrack.servo.ibvs_controller import IbvsOutput
from quadtrack.servo.states import LOST, TRACKING
from quadtrack.state import BaseState

#: name -> number of columns (1 for scalars)
CHANNELS_3 = ("ee", "target", "target_velocity", "v_T_hat", "e", "h_o", "h_t", "v_B", "v_B_cmd", "omega_B", "p_B",
              "omega_B_cmd")


class RunLog:
    """Arrays of one run, one row per servo step.

    Channels (all world frame unless named otherwise): ``t`` (s); ``ee``, ``target`` (m);
    ``target_velocity``, ``v_T_hat`` (m/s); ``e``, ``h_o``, ``h_t`` (camera frame); ``v_B``, ``v_B_cmd``
    (m/s); ``omega_B`` (rad/s, body frame), ``omega_B_cmd`` (the servo's angular-rate command, rad/s,
    body frame); ``p_B`` (m); ``roll``, ``pitch`` (rad); ``q_arm`` (rad),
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

    With ``spool`` (a folder, removed by :meth:`save`) the log keeps only ``chunk`` rows in memory
    and appends each full chunk to the spool, so a long run's memory stays flat; rows are still
    numbered from the start of the run.  While it runs, :meth:`window` reads the current chunk
    (and the row before it); after :meth:`save`, ``data`` reads the channels back from ``log.npz``.
    """

    def __init__(self, steps: int, dof: int, spool: Path | None = None, chunk: int = CHUNK_ROWS):
        self._spool = None if spool is None else Spool(spool)
        rows = steps if spool is None else min(steps, chunk)
        self._base = 0  # the run's row number of buffer row 0
        self._last: dict[str, np.ndarray] = {}  # each channel's row before the buffer (after a flush)
        self._rows = 0  # rows recorded so far (after truncate: kept)
        self.data: dict[str, np.ndarray] = {"t": np.zeros(rows), "roll": np.zeros(rows),
                                            "pitch": np.zeros(rows), "lost": np.zeros(rows),
                                            "coasting": np.zeros(rows),
                                            "arm_active": np.zeros(rows), "state": np.zeros(rows),
                                            "target_visible": np.ones(rows)}
        for name in CHANNELS_3:
            self.data[name] = np.zeros((rows, 3))
        self.data["q_arm"] = np.zeros((rows, dof))
        self.data["q_arm_dot_cmd"] = np.zeros((rows, dof))
        self.reasons: list[tuple[float, str]] = []

    def _index(self, k: int) -> int:
        """Buffer row of the run's row ``k``, flushing a full buffer to the spool first."""
        i = k - self._base
        if i == len(self.data["t"]) and self._spool is not None:
            self._flush(i)
            i = 0
        self._rows = max(self._rows, k + 1)
        return i

    def _flush(self, n: int) -> None:
        self._spool.append(self.data, n)
        self._last = {name: arr[n - 1].copy() for name, arr in self.data.items()}
        self._base += n
        for name, arr in self.data.items():
            arr[:] = 1.0 if name == "target_visible" else 0.0

    def row(self, name: str, k: int) -> np.ndarray:
        """Row ``k`` (the run's numbering) of channel ``name``: in the buffer, or the row just before it."""
        i = k - self._base
        if i < 0:
            if i == -1 and name in self._last:
                return self._last[name]
            raise IndexError(f"row {k} of {name} was streamed to disk; rows from {self._base - 1} are in memory")
        return self.data[name][i]

    @property
    def recorded(self) -> int:
        """Rows recorded so far."""
        return self._rows

    def window(self) -> Mapping[str, _Rows]:
        """The channels by the run's row numbers, for the rows still in memory (a recording reads the
        current row and the one before)."""
        return {name: _Rows(self, name) for name in self.data}

    def record(self, k: int, t: float, out: IbvsOutput, base: BaseState, q_arm: np.ndarray, ee: np.ndarray | None,
               target: np.ndarray, target_velocity: np.ndarray, p_B: np.ndarray, state: int | None = None,
               visible: bool = True) -> None:
        d = self.data
        previous_lost = self.row("lost", k - 1) if k > 0 else 0.0
        k = self._index(k)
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
                            ("omega_B_cmd", out.command.omega_B),
                            ("p_B", p_B)):
            d[name][k] = value
        d["q_arm"][k] = q_arm
        d["q_arm_dot_cmd"][k] = out.command.q_arm_dot
        self.note_reason(t, out.lost, out.reason, previous_lost)

    #: the channels of a row that the servo's side of a run computes (``record`` without the truth)
    SERVO_CHANNELS = ("t", "roll", "pitch", "lost", "coasting", "arm_active", "state", "v_T_hat", "e", "h_o", "h_t",
                      "v_B", "v_B_cmd", "omega_B", "omega_B_cmd", "p_B", "q_arm_dot_cmd")

    def record_row(self, k: int, values: dict, reason: str) -> None:
        """Row ``k`` from channel values computed elsewhere (another process's ``record``: the
        controller node's); ``reason``: the servo's loss reason at that row."""
        previous_lost = self.row("lost", k - 1) if k > 0 else 0.0
        i = self._index(k)
        for name, value in values.items():
            self.data[name][i] = value
        self.note_reason(float(values["t"]), bool(values["lost"]), reason, previous_lost)

    def note_reason(self, t: float, lost: bool, reason: str, previous_lost: float) -> None:
        """One entry at the start of every loss episode (``previous_lost``: the row before's ``lost``),
        and whenever its reason changes."""
        starts = previous_lost < 0.5
        if lost and (starts or not self.reasons or self.reasons[-1][1] != reason):
            self.reasons.append((t, reason))

    def record_state(self, k: int, world, joints, imu, grf: np.ndarray, mpc_ms: float, pixels: np.ndarray | None,
                     n_points: int) -> None:
        """The state and sensor channels of row ``k`` (see the class docstring) from a ``MujocoWorld``;
        ``imu``: the reading the estimator last used (its ``quat`` None when the IMU reports no
        orientation: logged as NaN)."""
        d = world.data
        k = self._index(k)
        nan3 = np.full(3, np.nan)
        gyro, accel = (nan3, nan3) if imu is None else (imu.gyro, imu.accel)  # None: not read yet
        quat = np.full(4, np.nan) if imu is None or imu.quat is None else imu.quat
        px = np.full(2 * n_points, np.nan)
        if pixels is not None and np.shape(pixels) == (n_points, 2):  # a partial detection is no detection
            px = np.asarray(pixels, float).reshape(-1)
        for name, value in (("qpos", d.qpos), ("qvel", d.qvel), ("mocap_pos", d.mocap_pos.reshape(-1)),
                            ("imu_gyro", gyro), ("imu_accel", accel), ("imu_quat", quat),
                            ("q_legs", joints.q_legs), ("dq_legs", joints.dq_legs), ("dq_arm", joints.dq_arm),
                            ("gripper_opening", joints.gripper_opening), ("grf", np.reshape(grf, -1)), ("ctrl", d.ctrl),
                            ("mpc_ms", mpc_ms), ("pixels", px)):
            value = np.asarray(value, float)
            if name not in self.data:
                self.data[name] = np.zeros((len(self.data["t"]), *value.shape))
            self.data[name][k] = value

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows (a run that recorded fewer steps than it allocated)."""
        keep = max(0, n - self._base)
        self.data = {k: v[:keep] for k, v in self.data.items()}
        self._rows = n

    def save(self, out_dir: Path) -> None:
        """Write ``log.npz`` and ``log.csv`` into ``out_dir``; a streamed log then reads its channels
        back from ``log.npz`` (``data`` becomes a read-only mapping) and its spool is removed."""
        if self._spool is None:
            np.savez_compressed(out_dir / "log.npz", **self.data)
            columns = [arr.reshape(len(arr), -1) for arr in self.data.values()]
            np.savetxt(out_dir / "log.csv", np.hstack(columns), delimiter=",", header=_csv_header(self.data),
                       comments="", fmt="%.6g")
            return
        n = self._rows - self._base
        self._spool.append(self.data, n)
        self._spool.write_npz(out_dir / "log.npz")
        self._spool.write_csv(out_dir / "log.csv", _csv_header(self.data))
        self._spool.remove()
        self._spool, self._base, self._last = None, 0, {}
        self.data = NpzChannels(out_dir / "log.npz")


def _csv_header(data: Mapping[str, np.ndarray]) -> str:
    """``log.csv``'s header: a scalar channel's name, or ``name_i`` for each column ``i``."""
    header = []
    for name, arr in data.items():
        header.extend([name] if arr.ndim == 1 else [f"{name}_{i}" for i in range(arr.shape[1])])
    return ",".join(header)


class _Rows:
    """One channel of a :class:`RunLog`, indexed by the run's row numbers (``log.row``)."""

    def __init__(self, log: RunLog, name: str):
        self.log, self.name = log, name

    def __getitem__(self, k: int) -> np.ndarray:
        return self.log.row(self.name, k)

    @property
    def shape(self) -> tuple[int, ...]:
        """``(rows recorded so far, *shape of a row)``, as the whole channel's array would have."""
        return (self.log.recorded, *self.log.data[self.name].shape[1:])
