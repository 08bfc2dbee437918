"""Typed configuration of the simulated world: physics, ground, target appearance, sensor imperfections."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quadtrack.errors import ConfigError, require
from quadtrack.state import FEATURE_DROP, FEATURE_SIDE

#: ``WorldConfig.render_async``: make the onboard frames on a worker thread where the camera's
#: latency allows it (``"auto"``), or always in the loop (``"off"``).
RENDER_ASYNC = ("auto", "off")
#: What the target carries for the detector: four ArUco markers, or a textured household-like box
#: (for the bounding-box detector path).
TARGET_KINDS = ("markers", "object")


@dataclass(frozen=True)
class SensorNoise:
    """Errors of the sensor readings (default none: ideal sensors).

    White noise is zero-mean Gaussian (standard deviations per sample); each IMU bias starts at a
    value drawn uniformly in ``[-bias, bias]`` per axis and then walks: ``b += N(0, walk^2 dt)``
    over the ``dt`` s between two readings (a random walk of density ``walk``).  The encoders
    round the joint angle to ``joint_resolution`` and the joint rate to ``joint_rate_resolution``
    (0: no rounding).  ``sim.sensor_models`` has the datasheet values of the realistic profile.

    Attributes:
        gyro: white noise (rad/s).  accel: white noise (m/s^2).
        gyro_bias: turn-on bias bound (rad/s).  gyro_bias_walk: bias random walk (rad/s/sqrt(s)).
        accel_bias: turn-on bias bound (m/s^2).  accel_bias_walk: bias random walk (m/s^2/sqrt(s)).
        imu_orientation: the IMU also reports its orientation (an AHRS; the simulator's exact
            quaternion).  ``False`` for a 6-axis IMU: the controller then estimates the attitude
            from gyro and accelerometer itself.
        joint_pos: (rad).  joint_vel: (rad/s) white noise.
        joint_resolution: encoder quantum of a joint angle (rad).
        joint_rate_resolution: quantum of the reported joint rate (rad/s).
        pixel: per-channel image noise (0-255 intensity units).
    """

    gyro: float = 0.0
    accel: float = 0.0
    gyro_bias: float = 0.0
    gyro_bias_walk: float = 0.0
    accel_bias: float = 0.0
    accel_bias_walk: float = 0.0
    imu_orientation: bool = True
    joint_pos: float = 0.0
    joint_vel: float = 0.0
    joint_resolution: float = 0.0
    joint_rate_resolution: float = 0.0
    pixel: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gyro", "accel", "gyro_bias", "gyro_bias_walk", "accel_bias", "accel_bias_walk", "joint_pos",
                     "joint_vel", "joint_resolution", "joint_rate_resolution", "pixel"):
            v = getattr(self, name)
            require(math.isfinite(v) and v >= 0, ConfigError,
                    f"noise {name} must be a finite value >= 0, got {v}")

    @property
    def imu_ideal(self) -> bool:
        """No IMU error at all (readings are the simulator's)."""
        return not (self.gyro or self.accel or self.gyro_bias or self.gyro_bias_walk or self.accel_bias
                    or self.accel_bias_walk)

    @property
    def joints_ideal(self) -> bool:
        """No encoder error at all."""
        return not (self.joint_pos or self.joint_vel or self.joint_resolution or self.joint_rate_resolution)


@dataclass(frozen=True)
class CameraTiming:
    """When onboard frames arrive.

    Attributes:
        latency: least age of a frame when it is delivered (s), >= 0.
        latency_jitter: each frame's age at delivery is ``latency + U(0, latency_jitter)`` (s).
        drop_probability: chance that a requested frame is lost, in [0, 1).
    """

    latency: float = 0.0
    latency_jitter: float = 0.0
    drop_probability: float = 0.0

    def __post_init__(self) -> None:
        require(math.isfinite(self.latency) and self.latency >= 0, ConfigError,
                f"camera latency must be >= 0 s, got {self.latency}")
        require(math.isfinite(self.latency_jitter) and self.latency_jitter >= 0, ConfigError,
                f"camera latency_jitter must be >= 0 s, got {self.latency_jitter}")
        require(0 <= self.drop_probability < 1, ConfigError,
                f"frame drop probability must lie in [0, 1), got {self.drop_probability}")


@dataclass(frozen=True)
class ModelMismatch:
    """How far the simulated world is from the controller's nominal description, drawn from the
    world's seed (default none: the simulator is the description).

    Attributes:
        mass_fraction: each robot link's mass (and inertia) is scaled by ``1 + U(-f, f)``; the
            gripper's links are the arm's payload.
        ground_friction_range: ``(low, high)``: the ground's friction is drawn uniformly in it;
            ``None`` keeps ``WorldConfig.ground_friction``.
        object_mass_fraction: the graspable object's mass is scaled by ``1 + U(-f, f)``.
        object_friction_range: ``(low, high)``: the object's friction (used for its contacts with
            the fingers) is drawn in it; ``None`` keeps the nominal one.
    """

    mass_fraction: float = 0.0
    ground_friction_range: tuple[float, float] | None = None
    object_mass_fraction: float = 0.0
    object_friction_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("mass_fraction", "object_mass_fraction"):
            v = getattr(self, name)
            require(math.isfinite(v) and 0 <= v < 1, ConfigError, f"mismatch {name} must lie in [0, 1), got {v}")
        for name in ("ground_friction_range", "object_friction_range"):
            r = getattr(self, name)
            if r is not None:
                r = tuple(float(v) for v in r)
                object.__setattr__(self, name, r)  # a range read back from JSON arrives as a list
                require(len(r) == 2 and all(math.isfinite(v) for v in r) and 0 < r[0] <= r[1], ConfigError,
                        f"mismatch {name} must be (low, high) with 0 < low <= high, got {r}")

    @property
    def none(self) -> bool:
        return not (self.mass_fraction or self.object_mass_fraction or self.ground_friction_range
                    or self.object_friction_range)


@dataclass(frozen=True)
class WorldConfig:
    """The MuJoCo world around the robot.

    Attributes:
        timestep: physics step (s); 1 kHz by default (ARCHITECTURE.md rates).
        ground_friction: sliding friction coefficient of the ground (used for every contact with it).
        target_kind: one of :data:`TARGET_KINDS`.
        marker_side: side of each ArUco marker's black square (m).  0.06 m keeps the top markers
            clear of the graspable object (0.05 m above their centres) and, seen from the onboard
            camera, below the gripper held at the arm's ready pose.
        marker_margin: white border around each marker (m).
        marker_texture_px: pixels per marker side in the generated texture.
        feature_side: side of the square of feature points (marker centres) (m).
        feature_drop: distance of the feature square's centre below the grasp point (m).
        object_size: full extents of the graspable box at the grasp point (m), (3,).
        third_person_size: (width, height) of the third-person camera image (px).
        noise: sensor noise.  camera_timing: latency and frame drops.
        mismatch: the simulated robot and object against the controller's nominal description.
        seed: seed of the noise and frame-drop generator and of the mismatch draw.
        render_async: one of :data:`RENDER_ASYNC`.  ``"auto"``: where a frame is never delivered at
            its own exposure (``camera_timing.latency > 0``), it is rendered, noised and detected on
            a worker thread while the loop runs on (``sim.camera_worker``), with the same results
            as ``"off"`` (rendered in the loop, serially); zero latency always renders in the loop.
    """

    timestep: float = 0.001
    ground_friction: float = 0.8
    target_kind: str = "markers"
    marker_side: float = 0.06
    marker_margin: float = 0.015
    marker_texture_px: int = 180
    feature_side: float = FEATURE_SIDE
    feature_drop: float = FEATURE_DROP
    object_size: tuple[float, float, float] = (0.04, 0.04, 0.05)
    third_person_size: tuple[int, int] = (640, 480)
    noise: SensorNoise = field(default_factory=SensorNoise)
    camera_timing: CameraTiming = field(default_factory=CameraTiming)
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)
    seed: int = 0
    render_async: str = "auto"

    @property
    def least_friction(self) -> float:
        """The least ground friction this world may have: the low end of the mismatch's friction
        range, else ``ground_friction`` (what a controller may be told to expect)."""
        r = self.mismatch.ground_friction_range
        return float(r[0]) if r is not None else float(self.ground_friction)

    def __post_init__(self) -> None:
        require(1e-4 <= self.timestep <= 0.01, ConfigError,
                f"timestep must lie in [0.0001, 0.01] s, got {self.timestep}")
        require(math.isfinite(self.ground_friction) and self.ground_friction > 0, ConfigError,
                f"ground_friction must be > 0, got {self.ground_friction}")
        require(self.target_kind in TARGET_KINDS, ConfigError,
                f"target_kind must be one of {TARGET_KINDS}, got {self.target_kind!r}")
        require(0 < self.marker_side and self.marker_margin >= 0, ConfigError,
                "marker_side must be > 0 m and marker_margin >= 0 m")
        require(self.marker_side + 2 * self.marker_margin < self.feature_side, ConfigError,
                f"markers with their border ({self.marker_side + 2 * self.marker_margin} m) must be "
                f"smaller than the feature spacing ({self.feature_side} m)")
        require(60 <= self.marker_texture_px <= 4096, ConfigError,
                f"marker_texture_px must lie in [60, 4096], got {self.marker_texture_px}")
        require(all(s > 0 for s in self.object_size), ConfigError, "object_size must be > 0 m in each axis")
        require(self.render_async in RENDER_ASYNC, ConfigError,
                f"render_async must be one of {', '.join(RENDER_ASYNC)}, got {self.render_async!r}")
        require(all(0 < s <= 8192 for s in self.third_person_size), ConfigError,
                f"third_person_size must lie in (0, 8192] px, got {self.third_person_size}")
