"""Run configuration: one typed dataclass, written next to every run's results and re-loadable.

``quadtrack run --config DIR/config.json`` repeats a run exactly (same seed, same gains, same
target motion, which is stored resolved in the file).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ConfigDict, TypeAdapter, ValidationError, with_config

from quadtrack.arm.computed_torque import ArmControlConfig
from quadtrack.arm.grasp import GraspConfig
from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.settings import RecordingConfig
from quadtrack.locomotion.controller import LocomotionConfig
from quadtrack.robot.catalog import DEFAULT_ROBOT, check_robot
from quadtrack.robot.description import RobotDescription
from quadtrack.servo.behaviours import BehaviourConfig
from quadtrack.servo.ibvs_controller import IbvsConfig
from quadtrack.sim.fall import FallRule
from quadtrack.sim.faults import FaultSpec
from quadtrack.sim.kinematic_world import KinematicWorldConfig
from quadtrack.sim.rates import Rates
from quadtrack.sim.safe_stop_limits import SafeStopLimits
from quadtrack.sim.servo_loop import FEATURE_SOURCES
from quadtrack.sim.world_config import WorldConfig
from quadtrack.validation import MAX_SEED, check_plain_data, format_validation_error, read_data_file

WORLDS = ("kinematic", "dynamic")
OBSERVERS = ("sto", "none", "kalman")
BEHAVIOUR_MODES = ("auto", "paper", "full")
#: the paper's observers run the paper's law alone unless the behaviours are asked for
PAPER_OBSERVERS = ("sto", "none")
#: where the servo's features come from (``sim.servo_loop``, their one definition)
FEATURES = FEATURE_SOURCES
DETECTORS = ("markers", "bbox")
#: ``ideal``: the simulator's exact readings; ``realistic``: ``sim.sensor_models`` (datasheet errors,
#: camera latency and drops, model mismatch, the controller's own attitude estimate).
SENSORS = ("ideal", "realistic")
#: Largest number anywhere in a configuration (SI units: no mass, length, gain or rate comes close;
#: larger ones overflow the robot's mass properties and the simulator).
MAX_MAGNITUDE = 1e9
#: Longest run (s of simulated time): the 30 Hz log of an hour is some 40 MB.
MAX_DURATION = 3600.0


@dataclass(frozen=True)
class RunConfig:
    """Everything a run depends on.

    Attributes:
        scenario: a scenario name (``quadtrack scenarios``) or ``"custom"`` with ``target`` given.
        world: ``"dynamic"`` (MuJoCo, rendered images; default) or ``"kinematic"``.
        observer: ``"sto"`` (the paper's STO), ``"none"`` (woSTO) or ``"kalman"`` (the target track,
            ``servo.target_kalman``; the default) — also sets ``ibvs.observer``.
        behaviours: ``"full"`` (search, approach, track, grasp, lost: ``servo.behaviours``) or
            ``"paper"`` (the paper's law alone); ``"auto"`` resolves to ``"paper"`` for the paper's
            observers, ``"full"`` otherwise (in either world), and the resolved value is what
            the run records.
        behaviour: thresholds and limits of the behaviours.
        seed: seed of every random number in the run.
        duration: simulated time (s).
        settle: metrics called "mean" average over ``t >= settle`` (s).
        target: the target motion in the ``--target FILE`` format (resolved).
        grasp: close the gripper and judge the grasp (the ``grasp-*`` scenarios; dynamic world).
        features: ``"image"`` (detector on the rendered image) or ``"ground-truth"`` (an ablation:
            the true feature points projected through the camera model).
        detector: ``"markers"`` (ArUco) or ``"bbox"`` (bounding-box corners of the object).
        sensors: one of :data:`SENSORS`; ``realistic`` has been applied to ``sim``
            (:func:`with_sensors`), whose fields say exactly what the run simulated.
        video: write ``video.mp4`` (onboard and third-person views; dynamic world).
        rates: every loop's rate (``sim.rates``: physics, torques, estimator, MPC, servo); the
            physics step ``sim.timestep`` and the estimator's ``locomotion.estimator.rate_hz``
            are set from it (the file holds only the rates block, their one source).
        safe_stop: what latches the safe stop and how the robot then stands (``sim.safe_stop_limits``).
        ibvs: servo configuration.  kinematic: kinematic-world configuration.
        sim: MuJoCo world.  locomotion: legged controller.  arm: arm torque loop.  grasp_config: grasp.
        robot_model: the robot (``--robot``): a built-in robot's name (``quadtrack robots``) or a
            mapping file (``.yaml``) of a user's MJCF; it gives the simulated model and the
            default of ``robot``.
        robot: the robot description (every mass, length and limit) the controller's models come
            from, so a run records the robot it ran; left out (None), it is ``robot_model``'s own,
            and :func:`resolve` sets it from ``robot_model`` before applying the layers' own
            ``robot`` fields (a refinement of that robot: a heavier trunk, other limits).  Its
            ``name`` must be ``robot_model``: a description of another robot is refused.
        faults: faults injected into the run (``sim.faults``; dynamic world; ``quadtrack faults``).
        fall: when the run counts as a fall (``sim.fall``: relative to the robot's standing height
            and tilt); the metrics' ``fell``, apart from ``safe_stop``.
        recording: what ``--record`` / ``quadtrack export`` keep (``experiments.recording.settings``).
    """

    scenario: str
    world: str = "dynamic"
    observer: str = "kalman"
    behaviours: str = "auto"
    seed: int = 0
    duration: float = 30.0
    settle: float = 10.0
    target: dict[str, Any] = field(default_factory=dict)
    grasp: bool = False
    features: str = "image"
    detector: str = "markers"
    sensors: str = "ideal"
    video: bool = False
    rates: Rates = field(default_factory=Rates)
    safe_stop: SafeStopLimits = field(default_factory=SafeStopLimits)
    ibvs: IbvsConfig = field(default_factory=IbvsConfig)
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    kinematic: KinematicWorldConfig = field(default_factory=KinematicWorldConfig)
    sim: WorldConfig = field(default_factory=WorldConfig)
    locomotion: LocomotionConfig = field(default_factory=LocomotionConfig)
    arm: ArmControlConfig = field(default_factory=ArmControlConfig)
    grasp_config: GraspConfig = field(default_factory=GraspConfig)
    robot_model: str = DEFAULT_ROBOT
    robot: RobotDescription | None = None
    faults: tuple[FaultSpec, ...] = ()
    fall: FallRule = field(default_factory=FallRule)
    recording: RecordingConfig = field(default_factory=RecordingConfig)

    def __post_init__(self) -> None:
        if self.world not in WORLDS:
            raise ConfigError(f"unknown world {self.world!r}; allowed: {', '.join(WORLDS)}")
        if self.observer not in OBSERVERS:
            raise ConfigError(f"unknown observer {self.observer!r}; allowed: {', '.join(OBSERVERS)}")
        if self.behaviours not in BEHAVIOUR_MODES:
            raise ConfigError(f"unknown behaviours {self.behaviours!r}; allowed: {', '.join(BEHAVIOUR_MODES)}")
        if self.behaviours == "auto":
            paper = self.observer in PAPER_OBSERVERS
            object.__setattr__(self, "behaviours", "paper" if paper else "full")
        if self.observer in PAPER_OBSERVERS and self.ibvs.latency_compensation:
            # the paper's observers take the frames as delivered, as the paper does: carried forward,
            # the features doubled the STO's distance under 50 ms of latency (0.018 m against 0.008 m,
            # tests/test_paper_scenarios.py); the compensation serves the kalman track's delayed fix
            object.__setattr__(self, "ibvs", dataclasses.replace(self.ibvs, latency_compensation=False))
        if not 0 <= self.seed <= MAX_SEED:
            raise ConfigError(f"seed must lie in [0, {MAX_SEED}], got {self.seed}")
        step = self.rates.servo_dt
        if not step <= self.duration <= MAX_DURATION:
            raise ConfigError(f"duration must lie in [{step:.4g}, {MAX_DURATION:g}] s (at least one servo step of "
                              f"1/rates.servo_hz), got {self.duration}")
        self._apply_rates()
        if not 0 <= self.settle < self.duration:
            raise ConfigError(f"settle must lie in [0, duration) s, got {self.settle} (duration {self.duration})")
        if self.features not in FEATURES:
            raise ConfigError(f"unknown features {self.features!r}; allowed: {', '.join(FEATURES)}")
        if self.sensors not in SENSORS:
            raise ConfigError(f"unknown sensors {self.sensors!r}; allowed: {', '.join(SENSORS)}")
        if self.sensors == "realistic" and self.world == "kinematic":
            raise ConfigError("sensors 'realistic' needs world 'dynamic' (the kinematic world has no sensors)")
        if self.detector not in DETECTORS:
            raise ConfigError(f"unknown detector {self.detector!r}; allowed: {', '.join(DETECTORS)}")
        if self.world == "kinematic":
            self._check_kinematic()
        check_robot(self.robot_model, "robot_model")
        if self.robot is None:
            from quadtrack.robot.catalog import resolve_robot

            object.__setattr__(self, "robot", resolve_robot(self.robot_model).description)
        # the simulated model is robot_model's, the controller's models are robot's: one robot
        if self.robot.name != self.robot_model:
            raise ConfigError(f"robot.name {self.robot.name!r} differs from robot_model {self.robot_model!r}: the "
                              "description is another robot's; allowed: robot_model's own description or a "
                              "refinement of it (leave robot out, or change only its values)")
        if self.faults and self.world != "dynamic":
            raise ConfigError("faults: fault injection needs the dynamic world (world = dynamic)")

    def _apply_rates(self) -> None:
        """The layers' own rate fields from the rates block (their one source in a run)."""
        sim = dataclasses.replace(self.sim, timestep=self.rates.physics_dt)
        estimator = dataclasses.replace(self.locomotion.estimator, rate_hz=self.rates.estimator_hz)
        object.__setattr__(self, "sim", sim)
        object.__setattr__(self, "locomotion", dataclasses.replace(self.locomotion, estimator=estimator))

    def _check_kinematic(self) -> None:
        """The kinematic world has no renderer, no camera timing, no gripper and no IMU or
        encoders: options it cannot honour are refused, not ignored."""
        noise = self.sim.noise
        unsupported = [
            ("a grasp (grasp scenarios)", self.grasp, "it has no gripper or contacts"),
            ("--video (video)", self.video, "it renders no images"),
            ("--detector (detector)", self.detector != "markers", "it projects the feature points; no detector runs"),
            ("--latency (sim.camera_timing.latency)", self.sim.camera_timing.latency != 0, "it has no camera timing"),
            ("--drop (sim.camera_timing.drop_probability)", self.sim.camera_timing.drop_probability != 0,
             "it has no camera timing"),
            ("IMU or encoder noise (sim.noise)", any((noise.gyro, noise.accel, noise.joint_pos, noise.joint_vel)),
             "it has no IMU or encoders; only the pixel noise applies"),
        ]
        for name, given, why in unsupported:
            if given:
                raise ConfigError(f"the kinematic world cannot honour {name}: {why}; use --world dynamic")


def runner_config(config: RunConfig):
    """The multi-rate runner's configuration from the run's: its rates block, safe-stop limits and
    fall rule (the run logs on its own): a ``sim.runner.RunnerConfig``."""
    from quadtrack.sim.runner import RunnerConfig

    r = config.rates
    return RunnerConfig(torque_rate_hz=r.torque_hz, mpc_rate_hz=r.mpc_hz, servo_rate_hz=r.servo_hz,
                        safe_stop=config.safe_stop, fall=config.fall, log=False)


def with_sensors(config: RunConfig, sensors: str) -> RunConfig:
    """``config`` with the sensing profile ``sensors`` (:data:`SENSORS`) applied to its world."""
    data = _with_sensor_profile(to_dict(config), sensors)
    return dataclasses.replace(config, sensors=sensors, sim=from_dict(WorldConfig, data["sim"], "config.sim"),
                               locomotion=from_dict(LocomotionConfig, data["locomotion"], "config.locomotion"))


def with_robot(config: RunConfig, robot_model: str) -> RunConfig:
    """``config`` running the robot ``robot_model`` (``robot.catalog``), with its description."""
    data = _with_robot(to_dict(config), robot_model)
    return dataclasses.replace(config, robot_model=robot_model,
                               robot=from_dict(RobotDescription, data["robot"], "config.robot"))


#: Fields of a run's layers that its ``rates`` block sets (``RunConfig._apply_rates``): a run's file
#: leaves them out, and a layer that gives one is told where the rate lives.
RATE_FIELDS: dict[tuple[str, ...], str] = {("sim", "timestep"): "rates.physics_hz",
                                           ("locomotion", "estimator", "rate_hz"): "rates.estimator_hz"}
#: Former top-level rate fields and where they live now.
RENAMED_FIELDS: dict[str, str] = {"control_rate": "rates.servo_hz", "arm_rate": "rates.torque_hz"}


def to_dict(obj: Any) -> Any:
    """Plain JSON-ready structure of a (nested) dataclass; a :class:`RunConfig`'s without the
    fields its rates block sets (:data:`RATE_FIELDS`)."""
    if isinstance(obj, RunConfig):
        out = {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        for path in RATE_FIELDS:
            parent = out
            for key in path[:-1]:
                parent = parent[key]
            del parent[path[-1]]
        return out
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(x) for x in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def _strict_types(cls: type, seen: set[type]) -> None:
    """Give ``cls`` and every dataclass its fields reach pydantic's strict configuration: no type
    coercion, no NaN or infinity, no unknown keys.  The dataclasses stay plain; only pydantic
    reads ``__pydantic_config__``."""
    if cls in seen:
        return
    seen.add(cls)
    with_config(_STRICT)(cls)
    for hint in typing.get_type_hints(cls).values():
        stack = [hint]
        while stack:
            inner = stack.pop()
            if dataclasses.is_dataclass(inner) and isinstance(inner, type):
                _strict_types(inner, seen)
            stack.extend(typing.get_args(inner))


_STRICT = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")
_ADAPTERS: dict[type, TypeAdapter] = {}


def _adapter(cls: type) -> TypeAdapter:
    if cls not in _ADAPTERS:
        _strict_types(cls, set())
        _ADAPTERS[cls] = TypeAdapter(cls)
    return _ADAPTERS[cls]


def from_dict(cls: type, data: Any, where: str = "config") -> Any:
    """Validate plain data (:func:`to_dict`'s form) into dataclass ``cls``: strict types, every
    field's domain check (its ``__post_init__``), unknown keys refused; a missing field takes the
    dataclass's default.  Errors are one-line :class:`ConfigError` messages naming the field path."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    # the target has its own bounds (sim.target_motion); every other number is a physical quantity
    check_plain_data({k: v for k, v in data.items() if k != "target"}, where, max_magnitude=MAX_MAGNITUDE)
    try:
        # through JSON: strict types, and JSON arrays for the tuples
        config = _adapter(cls).validate_json(json.dumps(data))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where, cls)) from None
    if isinstance(config, RunConfig):
        from quadtrack.sim.target_motion import motion_from_dict

        motion_from_dict(config.target, f"{where}.target")
    return config


def scenario_defaults(name: str) -> RunConfig:
    """The configuration of the named scenario with every other field at its default."""
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario(name)
    return RunConfig(scenario=name, duration=scenario.duration, target=scenario.motion.to_dict(),
                     grasp=scenario.grasp)


def check_layer_rates(layer: dict[str, Any], where: str = "config") -> None:
    """Refuse a layer that sets a rate outside the ``rates`` block (:data:`RATE_FIELDS`,
    :data:`RENAMED_FIELDS`): one line naming the field and where its rate lives."""
    for name, home in RENAMED_FIELDS.items():
        if name in layer:
            raise ConfigError(f"{where}.{name} ({layer[name]!r}) is not a field; the rate is {home} "
                              f"(the rates block: {', '.join(f.name for f in dataclasses.fields(Rates))})")
    for path, home in RATE_FIELDS.items():
        node: Any = layer
        for key in path:
            node = node.get(key, _ABSENT) if isinstance(node, dict) else _ABSENT
        if node is not _ABSENT:
            raise ConfigError(f"{where}.{'.'.join(path)} ({node!r}) is set by {home}; give that instead "
                              "(a run's rates have one source, its rates block)")


_ABSENT = object()


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``override`` on ``base``: mappings merge key by key, anything else (a list, a number, the
    target motion as a whole) is replaced.  A layer that sets ``duration`` but not ``settle``
    brings the settle time down to at most half the duration."""
    out = dict(base)
    for key, value in override.items():
        if key != "target" and isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    duration, settle = override.get("duration"), out.get("settle")
    if "settle" not in override and _is_number(duration) and _is_number(settle):
        out["settle"] = min(settle, 0.5 * duration)
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def resolve(layers: list[dict[str, Any]], scenario: str | None = None) -> RunConfig:
    """The run configuration from override layers (a config file, the command line), applied in
    order on the defaults of ``scenario`` (or of the ``scenario`` the layers name).  A name that
    is not a known scenario is a custom run and needs a ``target``."""
    from quadtrack.experiments.run.scenarios import SCENARIOS

    name = scenario
    for layer in layers:
        if "scenario" in layer:
            if scenario is not None and layer["scenario"] != scenario:
                raise ConfigError(f"SCENARIO {scenario!r} and config.scenario {layer['scenario']!r} differ; "
                                  "allowed: the same name, or only one of them")
            name = layer["scenario"]
    for layer in layers:
        check_layer_rates(layer)
    has_target = any("target" in layer for layer in layers)
    if name is None and has_target:
        name = "custom"
    if name is None:
        raise ConfigError("give a SCENARIO name, --target FILE, or --config FILE")
    if not isinstance(name, str):
        raise ConfigError(f"config.scenario must be a string (a scenario name or 'custom'), got {name!r}")
    if name in SCENARIOS:
        data = to_dict(scenario_defaults(name))
    elif has_target:
        data = to_dict(RunConfig(scenario=name, target=SCENARIO_FREE_TARGET))
    elif name == "custom":
        raise ConfigError("a custom run needs a target motion: give --target FILE or config.target")
    else:
        scenario_defaults(name)  # the unknown-scenario error, listing the known ones
    robot_models = [layer["robot_model"] for layer in layers if "robot_model" in layer]
    if robot_models:  # under every layer: the controller scaled to the robot the run ends up with
        data = _scaled_to_robot(data, robot_models[-1])
    for layer in layers:
        if "sensors" in layer:  # the profile first: the layer's own sim fields (--latency ...) refine it
            data = _with_sensor_profile(data, layer["sensors"])
        if "robot_model" in layer:  # likewise the robot's description, refined by the layer's robot fields
            data = _with_robot(data, layer["robot_model"])
        if ("observer" in layer or "world" in layer) and "behaviours" not in layer:
            data = {**data, "behaviours": "auto"}  # resolved again for the layer's observer and world
        data = merge(data, layer)
    return from_dict(RunConfig, data)


def _with_sensor_profile(data: dict[str, Any], sensors: Any) -> dict[str, Any]:
    """``data`` (a resolved config as a dict) with the world of the sensing profile ``sensors``."""
    if sensors not in SENSORS:
        raise ConfigError(f"config.sensors must be one of {', '.join(SENSORS)}, got {sensors!r}")
    from quadtrack.sim.sensor_models import ideal_world, realistic_world

    sim = from_dict(WorldConfig, data["sim"], "config.sim")
    if sensors != "realistic":
        return {**data, "sim": to_dict(ideal_world(sim))}
    sim = realistic_world(sim)
    # the controller is told the least friction the profile's floors may have (never the one drawn)
    locomotion = merge(data["locomotion"], {"mpc": {"problem": {"mu": sim.least_friction}}})
    return {**data, "sim": to_dict(sim), "locomotion": locomotion}


def _with_robot(data: dict[str, Any], robot_model: Any) -> dict[str, Any]:
    """``data`` (a resolved config as a dict) running ``robot_model``, with its description."""
    from quadtrack.robot.catalog import resolve_robot

    robot = resolve_robot(check_robot(robot_model, "config.robot_model"))
    return {**data, "robot_model": robot_model, "robot": to_dict(robot.description)}


def _scaled_to_robot(data: dict[str, Any], robot_model: Any) -> dict[str, Any]:
    """``data`` (the scenario's defaults as a dict) with the controller values scaled to
    ``robot_model`` and its own ``controller`` block over them (``experiments.controller_scaling``),
    and the scenario's target moved with its ready tool position; every layer goes over this."""
    from quadtrack.experiments.run.controller_scaling import robot_layers, shifted_target
    from quadtrack.experiments.run.scenarios import SCENARIOS
    from quadtrack.robot.catalog import resolve_robot

    robot = resolve_robot(check_robot(robot_model, "config.robot_model"))
    defaults = to_dict(RunConfig(scenario="custom", target=SCENARIO_FREE_TARGET))
    out = data
    for layer in robot_layers(defaults, robot):
        out = merge(out, layer)
    if data.get("scenario") in SCENARIOS:
        out = {**out, "target": shifted_target(out["target"], robot)}
    return out


def robot_defaults(robot_model: str) -> RunConfig:
    """The run configuration of ``robot_model`` with no other layer: the defaults, the values
    derived for the robot and its own ``controller`` block (what ``walk`` takes its controller from)."""
    return resolve([{"robot_model": robot_model, "target": SCENARIO_FREE_TARGET}])


#: Placeholder target of a custom run until its layers give one (always replaced: ``resolve``
#: builds a custom run only when a layer carries a target).
SCENARIO_FREE_TARGET: dict[str, Any] = {"waypoints": [[0.0, 0.0, 0.0, 0.0]]}


def save_config(config: RunConfig, path: Path) -> None:
    path.write_text(json.dumps(to_dict(config), indent=2) + "\n")


def config_digest(config_text: str) -> str:
    """The SHA-256 (hex) of a ``config.json`` text: ``metrics.json`` names the configuration it ran."""
    import hashlib

    return hashlib.sha256(config_text.encode()).hexdigest()


def read_config_file(path: str | Path) -> dict[str, Any]:
    """A config file's contents (JSON, or YAML by suffix): a full ``config.json`` or a partial one."""
    data = read_data_file(path, "config")
    if not isinstance(data, dict):
        raise ConfigError(f"config {path} must hold a mapping of fields, got {type(data).__name__}")
    return data


def load_config(path: str | Path) -> RunConfig:
    """A run configuration from a file, missing fields from its scenario's defaults."""
    return resolve([read_config_file(path)])
