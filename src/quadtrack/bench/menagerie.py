"""Menagerie quadrupeds with Menagerie arms, composed, mapped and run through quadtrack.

    quadtrack bench menagerie --menagerie /path/to/mujoco_menagerie --out runs/menagerie
    quadtrack bench menagerie --menagerie DIR --out DIR --only go2-z1-hand --seeds 0 --checks walk
    python -m quadtrack.bench menagerie ...   (the same)

For each combination (:data:`COMBINATIONS`) this script

1. loads the quadruped and the arm (and a hand) from the Menagerie checkout with ``mujoco.MjSpec``,
   dropping the geoms whose mesh files the checkout lacks (some large visual meshes are not in every
   checkout), and attaches arm to trunk and hand to arm with ``MjSpec.attach``;
2. adds only what a user would add: a forward camera on the trunk (640x480, the authors' 69 deg
   field of view) and a grasp site between the fingers (its z axis the approach, its y axis the
   fingers' closing direction, the convention of ``robot.description``'s end effector);
3. writes ``OUT/NAME/NAME.xml`` (the composed MJCF, meshes referenced by absolute path: nothing of
   Menagerie is copied) and ``OUT/NAME/NAME.yaml`` (the mapping file of ``--robot FILE.yaml``): names
   only, the standing height and the arm's ready pose left to quadtrack's rules, as a new user would;
4. runs the issue's checks (``quadtrack robot check`` when the CLI has it, ``walk --vx 0.3
   --duration 8``, ``run line-0.3 --duration 20``, ``run grasp-static``) on each seed and prints one
   table row per combination and seed (a refusal shows as its one-line message).

Menagerie is Apache-2.0 / BSD licensed per model; this script reads its files and writes references
to them, it never copies them into this project.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtrack.cli.command import QUADTRACK_CLI

#: Name prefixes of the attached arm's and hand's elements (MuJoCo's attach needs one to keep names unique).
ARM_PREFIX, HAND_PREFIX = "arm/", "hand/"


@dataclass(frozen=True)
class Quadruped:
    """A Menagerie quadruped: its file (relative to the checkout), base body, joints per leg
    (FR, FL, RR, RL: hip abduction, thigh, knee), feet (a geom, site or body name per leg), where
    the arm and the camera go on the trunk (base frame, m) and an optional knee direction."""

    file: str
    base: str
    legs: dict[str, tuple[str, str, str, str]]
    arm_mount: tuple[float, float, float]
    camera: tuple[float, float, float]
    knee: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Arm:
    """A Menagerie arm (or a hand on an arm): its file, the body attached to the trunk, its joints,
    the body the grasp site goes on and the site's position there (m), the site's orientation
    there (w, x, y, z), its gripper joints, and a hand to attach (file, body, pos, quat) if any.

    The site is where the target's object sits in the open hand: between two fingers that close
    together, their pads' midpoint; for a gripper with one moving jaw (Z1's, Spot's), where the
    object rests on the fixed jaw (1-2 mm clear of it, ``quadtrack robot check``'s grasp clearance),
    so that the closing jaw presses it onto the fixed one instead of pushing it and the hand apart."""

    file: str
    base: str
    joints: tuple[str, ...]
    tool_body: str
    tool_pos: tuple[float, float, float]
    tool_quat: tuple[float, float, float, float]
    gripper: tuple[str, ...]
    gripper_open: tuple[float, ...] | None = None
    gripper_closed: tuple[float, ...] | None = None
    hand: tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]] | None = None


def _unitree(prefix_order=("FR", "FL", "RR", "RL"), feet=None) -> dict[str, tuple[str, str, str, str]]:
    feet = feet or {k: k for k in prefix_order}
    return {k: (f"{k}_hip_joint", f"{k}_thigh_joint", f"{k}_calf_joint", feet[k]) for k in prefix_order}


def _anybotics() -> dict[str, tuple[str, str, str, str]]:
    # ANYbotics names legs LF, RF, LH, RH and the joints HAA, HFE, KFE; the feet are unnamed spheres
    # in the SHANK bodies
    legs = {"FR": "RF", "FL": "LF", "RR": "RH", "RL": "LH"}
    return {k: (f"{v}_HAA", f"{v}_HFE", f"{v}_KFE", f"{v}_SHANK") for k, v in legs.items()}


#: Ry(+90 deg): a frame whose z axis is its parent's +x and whose y axis is its parent's y.
_Z_ALONG_X = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)

QUADRUPEDS: dict[str, Quadruped] = {
    "go2": Quadruped("unitree_go2/go2.xml", "base", _unitree(), (0.10, 0.0, 0.06), (0.30, 0.0, 0.02)),
    "go1": Quadruped("unitree_go1/go1.xml", "trunk", _unitree(), (0.10, 0.0, 0.06), (0.28, 0.0, 0.02)),
    # A1: the feet are unnamed sphere geoms in the calf bodies; the mapping names the body
    "a1": Quadruped("unitree_a1/a1.xml", "trunk", _unitree(feet={k: f"{k}_calf" for k in ("FR", "FL", "RR", "RL")}),
                    (0.08, 0.0, 0.06), (0.28, 0.0, 0.02)),
    "anymal_c": Quadruped("anybotics_anymal_c/anymal_c.xml", "base",
                          _anybotics(),
                          (0.12, 0.0, 0.10), (0.42, 0.0, 0.05),
                          knee={"FR": "backward", "FL": "backward", "RR": "forward", "RL": "forward"}),
    "anymal_b": Quadruped("anybotics_anymal_b/anymal_b.xml", "base",
                          _anybotics(),
                          (0.12, 0.0, 0.10), (0.40, 0.0, 0.05),
                          knee={"FR": "backward", "FL": "backward", "RR": "forward", "RL": "forward"}),
    "spot_arm": Quadruped("boston_dynamics_spot/spot_arm.xml", "body",
                          {"FR": ("fr_hx", "fr_hy", "fr_kn", "FR"), "FL": ("fl_hx", "fl_hy", "fl_kn", "FL"),
                           "RR": ("hr_hx", "hr_hy", "hr_kn", "HR"), "RL": ("hl_hx", "hl_hy", "hl_kn", "HL")},
                          (0.0, 0.0, 0.0), (0.45, 0.0, 0.05)),
}

_Z1 = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
_WX = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
_HAND = ("franka_emika_panda/hand.xml", "hand", (0.05, 0.0, 0.0), _Z_ALONG_X)

ARMS: dict[str, Arm] = {
    "z1-gripper": Arm("unitree_z1/z1_gripper.xml", "link00", _Z1, "link06", (0.185, 0.0, 0.029), _Z_ALONG_X,
                      ("jointGripper",), gripper_open=(-1.5,), gripper_closed=(0.0,)),
    "z1-hand": Arm("unitree_z1/z1.xml", "link00", _Z1, "link06", (0.05 + 0.1034, 0.0, 0.0), _Z_ALONG_X,
                   ("finger_joint1", "finger_joint2"), hand=_HAND),
    "wx250s": Arm("trossen_wx250s/wx250s.xml", "wx250s/base_link", _WX, "wx250s/gripper_link", (0.10, 0.0, 0.0),
                  _Z_ALONG_X, ("left_finger", "right_finger")),
    "vx300s": Arm("trossen_vx300s/vx300s.xml", "base_link", _WX, "gripper_link", (0.13, 0.0, 0.0), _Z_ALONG_X,
                  ("left_finger", "right_finger")),
    "spot": Arm("", "body", ("arm_sh0", "arm_sh1", "arm_el0", "arm_el1", "arm_wr0", "arm_wr1"), "arm_link_wr1",
                (0.19, 0.0, -0.009), _Z_ALONG_X, ("arm_f1x",), gripper_open=(-1.5,), gripper_closed=(0.0,)),
}

#: name -> (quadruped, arm).  The first six are the issue's table; the others are not named there.
COMBINATIONS: dict[str, tuple[str, str]] = {
    "go2-z1-gripper": ("go2", "z1-gripper"),
    "go2-z1-hand": ("go2", "z1-hand"),
    "go1-wx250s": ("go1", "wx250s"),
    "spot-arm": ("spot_arm", "spot"),
    "anymal_c-z1-hand": ("anymal_c", "z1-hand"),
    "a1-z1-hand": ("a1", "z1-hand"),
    "anymal_b-z1-hand": ("anymal_b", "z1-hand"),
    "go1-z1-hand": ("go1", "z1-hand"),
    "go1-vx300s": ("go1", "vx300s"),
}


def named(arm: Arm) -> Arm:
    """``arm`` with its element names as the composed model has them (prefixed by the attach)."""
    import dataclasses

    if not arm.file:
        return arm
    grip = HAND_PREFIX if arm.hand is not None else ARM_PREFIX
    return dataclasses.replace(arm, base=ARM_PREFIX + arm.base, joints=tuple(ARM_PREFIX + j for j in arm.joints),
                               tool_body=ARM_PREFIX + arm.tool_body, gripper=tuple(grip + j for j in arm.gripper))


def _load(mujoco, path: Path):
    """``path`` as an MjSpec without the geoms (and meshes) whose mesh files are missing; mesh and
    texture directories made absolute so the composed file refers to the checkout."""
    spec = mujoco.MjSpec.from_file(str(path))
    meshdir = (path.parent / (spec.meshdir or "")).resolve()
    texdir = (path.parent / (spec.texturedir or "")).resolve()
    missing = {m.name for m in spec.meshes if m.file and not (meshdir / m.file).is_file()}
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in missing:
            spec.delete(g)
    for m in list(spec.meshes):
        if m.name in missing:
            spec.delete(m)
        elif m.file:
            m.file = str(meshdir / m.file)
    for t in spec.textures:
        if t.file:
            t.file = str(texdir / t.file)
    spec.meshdir, spec.texturedir = "", ""
    for k in list(spec.keys):
        spec.delete(k)  # a keyframe of one part alone has the wrong qpos size for the composition
    return spec, sorted(missing)


def _forward_camera(body, pos, pitch_down: float = math.radians(8.0)) -> None:
    """A camera on ``body`` looking along its +x, tilted down by ``pitch_down`` (rad), 640x480
    with the authors' focal length (462.14 px)."""
    s, c = math.sin(pitch_down), math.cos(pitch_down)
    cam = body.add_camera(name="front_camera", pos=pos)
    # MuJoCo cameras look along -z with y up: x_cam = -y_B (right), y_cam = (s, 0, c) (up, tilted)
    x = np.array([0.0, -1.0, 0.0])
    y = np.array([s, 0.0, c])
    z = np.cross(x, y)
    R = np.column_stack([x, y, z])
    cam.quat = _quat(R)
    cam.resolution = (640, 480)
    cam.fovy = math.degrees(2.0 * math.atan(240.0 / 462.14))


def _quat(R) -> tuple[float, float, float, float]:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).reshape(9))
    return tuple(float(v) for v in q)


def compose(menagerie: Path, quad: Quadruped, arm: Arm):
    """The composed MjSpec and the list of dropped meshes."""
    import mujoco

    spec, dropped = _load(mujoco, menagerie / quad.file)
    base = spec.body(quad.base)
    if arm.file:
        arm_spec, d2 = _load(mujoco, menagerie / arm.file)
        dropped += d2
        frame = base.add_frame(pos=quad.arm_mount)
        frame.attach_body(arm_spec.body(arm.base), ARM_PREFIX, "")
    if arm.hand is not None:
        hand_file, hand_body, pos, quat = arm.hand
        hand_spec, d3 = _load(mujoco, menagerie / hand_file)
        dropped += d3
        frame = spec.body(named(arm).tool_body).add_frame(pos=pos, quat=quat)
        frame.attach_body(hand_spec.body(hand_body), HAND_PREFIX, "")
    spec.body(named(arm).tool_body).add_site(name="grasp_site", pos=arm.tool_pos, quat=arm.tool_quat,
                                      size=(0.008, 0.008, 0.008))
    _forward_camera(base, quad.camera)
    return spec, dropped


def mapping(quad: Quadruped, arm: Arm, xml_name: str) -> dict:
    """The mapping file's data: the names only; the standing height and the ready pose are left to
    quadtrack's rules (``robot.scaling``, ``robot.ready_pose``), as a new user would leave them."""
    arm = named(arm)
    legs: dict = {}
    for k, (hip, thigh, knee, foot) in quad.legs.items():
        legs[k] = {"hip": hip, "thigh": thigh, "calf": knee, "foot": foot}
        if k in quad.knee:
            legs[k]["knee"] = quad.knee[k]
    gripper: dict = {"joints": list(arm.gripper)}
    if arm.gripper_open is not None:
        gripper.update(open=list(arm.gripper_open), closed=list(arm.gripper_closed))
    arm_base = quad.base if not arm.file else arm.base
    return {
        "mjcf": xml_name,
        "summary": f"Menagerie {quad.file.split('/')[0]} with {arm.file.split('/')[0] or 'its own arm'}"
                   + (" and the Franka hand" if arm.hand else ""),
        "base": {"body": quad.base},
        "legs": legs,
        "arm": {"base_body": arm_base, "joints": list(arm.joints), "end_effector_site": "grasp_site"},
        "gripper": gripper,
        "camera": {"name": "front_camera",
                   "intrinsics": {"width": 640, "height": 480, "fx": 462.14, "fy": 462.14, "cx": 319.5,
                                  "cy": 239.5}},
    }


def write(menagerie: Path, out: Path, name: str) -> tuple[Path, list[str]]:
    """Compose combination ``name`` into ``out/name/``; its mapping file's path and the dropped meshes."""
    import yaml

    quad, arm = QUADRUPEDS[COMBINATIONS[name][0]], ARMS[COMBINATIONS[name][1]]
    spec, dropped = compose(menagerie, quad, arm)
    spec.compile()  # a composition MuJoCo refuses stops here, before any file is written
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    xml = folder / f"{name}.xml"
    xml.write_text(spec.to_xml())
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(mapping(quad, arm, xml.name), sort_keys=False))
    return path, dropped


def _run(args: list[str], timeout: float) -> tuple[int, str]:
    try:
        p = subprocess.run([*QUADTRACK_CLI, *args], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return 124, "timed out"
    lines = (p.stderr.strip() or p.stdout.strip()).splitlines()
    return p.returncode, lines[-1] if lines else ""


def _metrics(folder: Path) -> dict:
    f = folder / "metrics.json"
    return json.loads(f.read_text()) if f.is_file() else {}


def check(path: Path, out: Path, seed: int, checks: list[str], timeout: float) -> dict[str, str]:
    """The issue's checks on one mapping file and seed: a cell text per check."""
    cells: dict[str, str] = {}
    has_check = subprocess.run([*QUADTRACK_CLI, "robot", "check", "--help"], capture_output=True).returncode == 0
    if "check" in checks:
        if has_check:
            rc, last = _run(["robot", "check", str(path)], timeout)
            cells["check"] = "ok" if rc == 0 else f"exit {rc}: {last}"
        else:
            cells["check"] = "(no robot check)"
    if "walk" in checks:
        folder = out / f"walk-s{seed}"
        rc, last = _run(["walk", "--robot", str(path), "--vx", "0.3", "--duration", "8", "--out", str(folder),
                         "--overwrite", "--no-plot"], timeout)
        m = _metrics(folder)
        cells["walk"] = (f"fell={m.get('fell')} v_err={m.get('velocity_tracking_error_mean_mps', float('nan')):.3f}"
                         if rc == 0 and m else f"exit {rc}: {last}")
    for scenario, key in (("line-0.3", "line"), ("grasp-static", "grasp")):
        if key not in checks:
            continue
        folder = out / f"{scenario}-s{seed}"
        extra = ["--duration", "20"] if scenario == "line-0.3" else []
        rc, last = _run(["run", scenario, "--robot", str(path), "--seed", str(seed), "--out", str(folder),
                         "--overwrite", "--no-plots", *extra], timeout)
        m = _metrics(folder)
        if rc != 0 or not m:
            cells[key] = f"exit {rc}: {last}"
        elif key == "line":
            cells[key] = (f"d={m.get('ee_target_distance_mean_m', float('nan')):.4f} "
                          f"v={m.get('velocity_error_mean_mps', float('nan')):.3f} fell={m.get('fell')} "
                          f"lost={m.get('target_lost')}")
        else:
            cells[key] = f"grasp={m.get('grasp_success')} fell={m.get('fell')}"
    return cells


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--menagerie", type=Path, required=True, help="a mujoco_menagerie checkout")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--only", nargs="*", default=None,
                        help=f"combinations (default all: {', '.join(COMBINATIONS)})")
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--checks", nargs="*", default=["check", "walk", "line", "grasp"],
                        help="any of check, walk, line, grasp; none: only write the files")
    parser.add_argument("--timeout", type=float, default=1800.0, help="per command (s)")


def main(args: argparse.Namespace) -> int:
    from quadtrack.errors import ConfigError, require

    names = args.only or list(COMBINATIONS)
    for n in names:
        require(n in COMBINATIONS, ConfigError,
                f"--only: unknown combination {n!r}; allowed: {', '.join(COMBINATIONS)}")
    require(args.menagerie.is_dir(), ConfigError, f"--menagerie: {args.menagerie} is not a folder")
    # attaching a part with its own <option> (integrator) warns that the quadruped's is kept: intended
    warnings.filterwarnings("ignore", message="Attach conflict")
    rows = []
    for n in names:
        path, dropped = write(args.menagerie.resolve(), args.out.resolve(), n)
        print(f"{n}: wrote {path} (dropped meshes: {len(dropped)})", flush=True)
        for seed in args.seeds if args.checks else []:
            cells = check(path, path.parent, seed, args.checks, args.timeout)
            rows.append((n, seed, cells))
            print(f"  seed {seed}: " + " | ".join(f"{k}: {v}" for k, v in cells.items()), flush=True)
    if rows:
        keys = [k for k in ("check", "walk", "line", "grasp") if k in args.checks]
        print("\n| robot | seed | " + " | ".join(keys) + " |")
        print("|---|---|" + "---|" * len(keys))
        for n, seed, cells in rows:
            print(f"| {n} | {seed} | " + " | ".join(cells.get(k, "") for k in keys) + " |")
        (args.out / "table.json").write_text(json.dumps([{"robot": n, "seed": s, **c} for n, s, c in rows], indent=2))
    return 0

