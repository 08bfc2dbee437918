"""The realistic sensing profile: sensor errors from datasheets of the robot's class, and the model
mismatch between the simulated robot and the controller's nominal description.

``--sensors ideal`` is the simulator's exact readings (the paper's comparison); ``--sensors
realistic`` is :func:`realistic_world` applied to the world configuration.  Sources:

* **IMU: Bosch BMI088-class 6-axis MEMS IMU** (no orientation output: the controller's own
  attitude filter, ``locomotion.attitude_filter``, estimates it).  The BMI088's gyroscope is the
  BMG160's (Bosch Sensortec support, community.bosch-sensortec.com, "Why the power spectral
  density (PSD) of BMI088 Gyro(x/y/z) have strange peak point?", 2020): noise density
  0.014 °/s/√Hz, RMS noise ``ND sqrt(1.22 BW)`` at the 230 Hz filter setting (same thread);
  zero-rate offset ±1 °/s typical and offset temperature coefficient (TCO) 0.015 °/s/K (Bosch CISS
  manual, sec. 4.11.2, BMG160).  Accelerometer: noise density 150 µg/√Hz and TCO 1 mg/K (Bosch
  BMA255 in the BMI055, the BMI088's predecessor, as tabulated in "BMI160 | BMI055 | ICM-20602 |
  ICM-42688" on blog.csdn.net/dongqingyueyue/article/details/103731233; the BMI088's own
  accelerometer table was not found), bandwidth 234 Hz (1600 Hz output rate).
  Both are taken as calibrated before the robot stands up (the ±1 °/s zero-rate offset at boot,
  the accelerometer in the factory), the remaining offset being the TCO over ±5 K from the
  calibration temperature (0.075 °/s, 5 mg); bias random walks: the TCO over a board temperature
  drifting 1 K per minute.
* **Encoders: Unitree A1-class joint motor** (the Aliengo's motor family): a 14-bit rotor
  encoder (16384 counts per rotor turn) and the rotor speed in Q8.7 (1/128 rad/s), through the
  9.1:1 gear (unitreerobotics/unitree_actuator_sdk, ``motor_msg_A1B1.h``; ``queryGearRatio(A1)``
  = 9.1).  The rate's white noise is that of two quantised angles differenced over 1 ms.  The
  arm's encoders get the same model (no Kinova Gen2 encoder figures were found).
* **Camera**: 33–66 ms from exposure to delivery (one to two frames at 30 Hz, uniform), 2 %
  dropped frames, image noise 2 grey levels per channel — chosen, not from a datasheet.  The
  image noise has a stream of its own per frame (:class:`PixelNoise`), so a frame's noise does
  not depend on when the other sensors were read, and a frame can be noised off the loop's thread
  (``sim.camera_worker``).
* **Model mismatch**: each robot link's mass and inertia ±10 % (the gripper's links are the arm's
  payload), ground friction in [0.5, 1.0] (rubber feet on floors), the graspable object's mass
  ±30 % and friction in [0.7, 1.3] — drawn from the run's seed; the controller keeps the
  nominal description.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quadtrack.sim.world_config import CameraTiming, ModelMismatch, SensorNoise, WorldConfig

G = 9.80665  # m/s^2 per g (the datasheets' unit)
DEG = math.pi / 180.0

#: BMG160 / BMI088 gyroscope noise density (°/s/√Hz) and the filter bandwidth it is read at (Hz).
GYRO_NOISE_DENSITY_DPS = 0.014
GYRO_BANDWIDTH_HZ = 230.0
#: Zero-rate offset, typical (°/s; calibrated away at boot, for the record), and its temperature
#: coefficient (°/s/K).
GYRO_OFFSET_DPS = 1.0
GYRO_TCO_DPS_PER_K = 0.015
#: Accelerometer noise density (µg/√Hz), bandwidth (Hz) and offset temperature coefficient (mg/K).
ACCEL_NOISE_DENSITY_UG = 150.0
ACCEL_BANDWIDTH_HZ = 234.0
ACCEL_TCO_MG_PER_K = 1.0
#: Temperature spread around the factory calibration (K) and the drift of the board's temperature
#: while running (K per minute): what turns the TCOs into an offset and a random walk.
CALIBRATION_SPREAD_K = 5.0
TEMPERATURE_DRIFT_K_PER_MIN = 1.0
#: Bosch's factor from noise density to RMS noise over a bandwidth: RMS = ND sqrt(1.22 BW).
NOISE_BANDWIDTH_FACTOR = 1.22

#: Unitree A1-class joint motor: rotor encoder counts per turn, gear ratio, rotor-speed quantum.
ENCODER_COUNTS_PER_REV = 16384
GEAR_RATIO = 9.1
ROTOR_SPEED_QUANTUM = 1.0 / 128.0  # rad/s (Q8.7)
#: Interval over which the driver differences the angle into a rate (s).
RATE_DIFFERENCE_S = 0.001

#: Camera timing and image noise of the realistic profile (chosen: see the module docstring).
CAMERA_LATENCY_S, CAMERA_JITTER_S, CAMERA_DROP = 1.0 / 30.0, 1.0 / 30.0, 0.02
PIXEL_NOISE = 2.0

#: Model mismatch of the realistic profile.
MISMATCH = ModelMismatch(mass_fraction=0.10, ground_friction_range=(0.5, 1.0), object_mass_fraction=0.30,
                         object_friction_range=(0.7, 1.3))


def rms_noise(density: float, bandwidth_hz: float) -> float:
    """Per-sample standard deviation of white noise of ``density`` (unit/√Hz) read through a filter of
    ``bandwidth_hz``: ``density sqrt(1.22 bandwidth)`` (the datasheets' convention)."""
    return density * math.sqrt(NOISE_BANDWIDTH_FACTOR * bandwidth_hz)


def realistic_noise() -> SensorNoise:
    """The IMU and encoder errors of the realistic profile (SI units)."""
    joint_resolution = 2.0 * math.pi / (ENCODER_COUNTS_PER_REV * GEAR_RATIO)
    drift_per_sqrt_s = TEMPERATURE_DRIFT_K_PER_MIN / math.sqrt(60.0)  # K/√s: 1 K after one minute
    return SensorNoise(
        gyro=rms_noise(GYRO_NOISE_DENSITY_DPS * DEG, GYRO_BANDWIDTH_HZ),
        accel=rms_noise(ACCEL_NOISE_DENSITY_UG * 1e-6 * G, ACCEL_BANDWIDTH_HZ),
        gyro_bias=GYRO_TCO_DPS_PER_K * DEG * CALIBRATION_SPREAD_K,
        gyro_bias_walk=GYRO_TCO_DPS_PER_K * DEG * drift_per_sqrt_s,
        accel_bias=ACCEL_TCO_MG_PER_K * 1e-3 * G * CALIBRATION_SPREAD_K,
        accel_bias_walk=ACCEL_TCO_MG_PER_K * 1e-3 * G * drift_per_sqrt_s,
        imu_orientation=False,
        joint_resolution=joint_resolution,
        joint_rate_resolution=ROTOR_SPEED_QUANTUM / GEAR_RATIO,
        joint_vel=joint_resolution / (math.sqrt(6.0) * RATE_DIFFERENCE_S),
        pixel=PIXEL_NOISE,
    )


def ideal_world(world: WorldConfig) -> WorldConfig:
    """``world`` with exact sensors, no camera latency or drops and no model mismatch."""
    return dataclasses.replace(world, noise=SensorNoise(), camera_timing=CameraTiming(), mismatch=ModelMismatch())


def realistic_world(world: WorldConfig) -> WorldConfig:
    """``world`` with the realistic profile's sensor errors, camera timing and model mismatch."""
    timing = CameraTiming(latency=CAMERA_LATENCY_S, latency_jitter=CAMERA_JITTER_S, drop_probability=CAMERA_DROP)
    return dataclasses.replace(world, noise=realistic_noise(), camera_timing=timing, mismatch=MISMATCH)


class ImuErrors:
    """Bias and white noise of one IMU, advanced at each reading.

    ``b(t + dt) = b(t) + N(0, walk^2 dt)``; reading = truth + b + N(0, white^2), per axis, for the
    gyroscope and the accelerometer.  The turn-on biases are drawn in ``[-bias, bias]``.
    """

    def __init__(self, noise: SensorNoise, rng: np.random.Generator) -> None:
        self.noise, self._rng = noise, rng
        self.gyro_bias = rng.uniform(-noise.gyro_bias, noise.gyro_bias, 3) if noise.gyro_bias else np.zeros(3)
        self.accel_bias = rng.uniform(-noise.accel_bias, noise.accel_bias, 3) if noise.accel_bias else np.zeros(3)
        self._t: float | None = None

    def apply(self, t: float, gyro: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The readings at time ``t`` (s) of the true rate (rad/s) and specific force (m/s^2), (3,) each."""
        nz, rng = self.noise, self._rng
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        if dt > 0:
            if nz.gyro_bias_walk:
                self.gyro_bias = self.gyro_bias + rng.normal(0.0, nz.gyro_bias_walk * math.sqrt(dt), 3)
            if nz.accel_bias_walk:
                self.accel_bias = self.accel_bias + rng.normal(0.0, nz.accel_bias_walk * math.sqrt(dt), 3)
        gyro = gyro + self.gyro_bias + (rng.normal(0.0, nz.gyro, 3) if nz.gyro else 0.0)
        accel = accel + self.accel_bias + (rng.normal(0.0, nz.accel, 3) if nz.accel else 0.0)
        return gyro, accel


def camera_delay(timing: CameraTiming, rng: np.random.Generator) -> float:
    """Time (s) from a frame's exposure to its arrival: ``latency + U(0, latency_jitter)`` (no draw
    without jitter)."""
    return timing.latency + (rng.uniform(0.0, timing.latency_jitter) if timing.latency_jitter > 0 else 0.0)


#: Second word of the pixel noise's seed (after the world's seed; the frame's index is the third): "pixe".
PIXEL_STREAM = 0x70697865
#: Uniform draws per pixel value: the noise's quantiles are tabulated on this many levels.
PIXEL_LEVELS = 1 << 16


class PixelNoise:
    """Per-channel image noise of ``std`` grey levels: each 8-bit value ``v`` of frame ``k`` becomes
    ``clip(v + floor(std z), 0, 255)``, ``z ~ N(0, 1)`` independent per value, drawn from the stream
    ``(seed, PIXEL_STREAM, k)``.

    That is the law of truncating ``clip(v + std z, 0, 255)`` to 8 bits (``floor(v + x) = v +
    floor(x)`` for an integer ``v``; the offset's mean is -0.5, its standard deviation
    ``sqrt(std^2 + 1/12)``), drawn as an integer offset: a 16-bit uniform value per channel looked
    up in the table of ``floor(std z)``'s quantiles (:data:`PIXEL_LEVELS` levels: every offset's
    probability to within 2^-16, offsets beyond 4.3 ``std`` (1.7e-5 of the values) are cut to
    that), about a fifth of the cost of Gaussian doubles and a float image.
    """

    def __init__(self, std: float, seed: int) -> None:
        self.std, self.seed = float(std), int(seed)
        reach = int(math.ceil(8.0 * self.std)) + 1
        offsets = np.arange(-reach, reach + 1)
        # P(floor(std z) <= n) = Phi((n + 1) / std)
        cdf = np.array([0.5 * (1.0 + math.erf((n + 1) / (self.std * math.sqrt(2.0)))) for n in offsets])
        levels = (np.arange(PIXEL_LEVELS) + 0.5) / PIXEL_LEVELS
        self._table = offsets[np.minimum(np.searchsorted(cdf, levels, side="right"), len(offsets) - 1)].astype(
            np.int16)

    def apply(self, image: np.ndarray, k: int) -> np.ndarray:
        """Frame ``k``'s noisy copy of ``image`` ((h, w, 3) uint8)."""
        rng = np.random.default_rng([self.seed, PIXEL_STREAM, int(k)])
        u = rng.integers(0, PIXEL_LEVELS, size=image.shape, dtype=np.uint16)
        out = image.astype(np.int16)
        out += self._table[u]
        np.clip(out, 0, 255, out=out)
        return out.astype(np.uint8)


def quantise(x: np.ndarray, quantum: float) -> np.ndarray:
    """``x`` rounded to the nearest multiple of ``quantum`` (unchanged for 0)."""
    return np.round(x / quantum) * quantum if quantum > 0 else x


def apply_mismatch(model, world: WorldConfig, robot_bodies: list[int], object_body: int,
                   object_geom: int, ground_geom: int) -> dict:
    """Scale the compiled ``model``'s robot link masses and inertias, set the ground's and the object's
    friction and the object's mass, drawn from ``world.seed`` (its own stream: the sensor noise of a
    seed does not depend on the mismatch).  Returns what was drawn (for the record and the tests)."""
    mm = world.mismatch
    drawn: dict = {}
    if mm.none:
        return drawn
    rng = np.random.default_rng([world.seed, 0x6D69736D])  # "mism"
    if mm.mass_fraction:
        scale = 1.0 + rng.uniform(-mm.mass_fraction, mm.mass_fraction, len(robot_bodies))
        model.body_mass[robot_bodies] *= scale
        model.body_inertia[robot_bodies] *= scale[:, None]
        drawn["link_mass_scale"] = scale.tolist()
    if mm.ground_friction_range is not None:
        model.geom_friction[ground_geom, 0] = rng.uniform(*mm.ground_friction_range)
        drawn["ground_friction"] = float(model.geom_friction[ground_geom, 0])
    if mm.object_mass_fraction:
        s = 1.0 + rng.uniform(-mm.object_mass_fraction, mm.object_mass_fraction)
        model.body_mass[object_body] *= s
        model.body_inertia[object_body] *= s
        drawn["object_mass_kg"] = float(model.body_mass[object_body])
    if mm.object_friction_range is not None:
        # the object's own coefficient decides its contacts with the fingers (higher priority; with
        # equal priorities MuJoCo would take the larger of the two)
        model.geom_priority[object_geom] = int(model.geom_priority.max()) + 1
        model.geom_friction[object_geom, 0] = rng.uniform(*mm.object_friction_range)
        drawn["object_friction"] = float(model.geom_friction[object_geom, 0])
    return drawn
