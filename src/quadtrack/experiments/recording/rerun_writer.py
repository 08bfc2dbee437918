"""A run as a rerun recording (``recording.rrd``), streamed to the file tick by tick.

Entities, all on the timeline ``sim_time`` (the simulated time, s), so scrubbing it shows the
matching image, poses and curves:

* ``world/bodies/<body>`` — every body of the MuJoCo model posed in the world each tick, with its
  geoms (boxes, spheres, capsules, cylinders, ellipsoids, meshes, the ground) as static children;
* ``world/camera`` — the onboard camera's pose; ``world/camera/image`` its pinhole model and the
  onboard image (JPEG), with ``detected`` (the detector's feature pixels) and ``h_o`` / ``h_t``
  (the pixels of the target's and the virtual points' centroid directions) drawn on it;
* ``world/paths/target``, ``world/paths/end_effector`` — the paths so far;
* ``plots/...`` — the true and estimated target velocity, ``e``, the body and arm commands, the
  MPC's ground reaction forces and its update time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.experiments.recording.scene import (
    PathTrace,
    body_names,
    centroid_pixel,
    detected_pixels,
    matrix_to_xyzw,
    xyzw,
)
from quadtrack.vision.camera import PinholeCamera

#: servo ticks (30 Hz) between checks that rerun's file sink is still writing (one a second)
CHECK_EVERY = 30
#: how long (s) a check waits for the sink to catch up
FLUSH_TIMEOUT_S = 30.0

TIMELINE = "sim_time"
JPEG_QUALITY = 85
FEET = ("FR", "FL", "RR", "RL")
#: half-extent (m) of the ground drawn for MuJoCo's infinite plane
GROUND_HALF_SIZE = 10.0
#: (name, log channel, series names) of the time series
SERIES = (
    ("plots/target_velocity/true", "target_velocity", ("x", "y", "z")),
    ("plots/target_velocity/estimated", "v_T_hat", ("x", "y", "z")),
    ("plots/visual_error_e", "e", ("x", "y", "z")),
    ("plots/commands/v_B", "v_B_cmd", ("x", "y", "z")),
    ("plots/commands/omega_B", "omega_B", ("x", "y", "z")),
    ("plots/mpc/grf", "grf", tuple(f"{f}_{a}" for f in FEET for a in "xyz")),
    ("plots/mpc/update_ms", "mpc_ms", ("build + solve",)),
)


class RerunWriter:
    """Streams a run to ``path`` (see the module docstring)."""

    def __init__(self, path: Path, title: str):
        import os

        # rerun's Rust side logs a failed write in several lines of its own; the run reports it in one
        # (``_write_error``).  A user's own RUST_LOG is kept.
        os.environ.setdefault("RUST_LOG", "off")
        import rerun as rr

        self.rr = rr
        self.path = path
        # a recording id of its own per run (two runs opened together stay apart); the title is
        # the recording's name
        import uuid

        self.rec = rr.RecordingStream("quadtrack", recording_id=f"{title}-{uuid.uuid4()}")
        self.rec.set_log_time_enabled(False)  # one timeline, the simulated time: no wall-clock stamps
        self.rec.save(str(path))
        self._ticks = 0
        self._started = False
        self.camera: PinholeCamera | None = None
        self.traces = {name: PathTrace(name) for name in ("target", "ee")}  # drawn as they grow

    def _start(self, world, log: dict) -> None:
        rr, rec, model = self.rr, self.rec, world.model
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.bodies = body_names(model)
        for g in range(model.ngeom):
            self._log_geom(model, g)
        cam = world.desc.camera
        self.camera = PinholeCamera(cam)
        rec.log("world/camera/image", rr.Pinhole(image_from_camera=self.camera.K, resolution=[cam.width, cam.height],
                                                 camera_xyz=rr.ViewCoordinates.RDF), static=True)
        rec.log("world/camera/image/h_o", rr.Points2D.from_fields(colors=[[255, 64, 64]], radii=[6.0]), static=True)
        rec.log("world/camera/image/h_t", rr.Points2D.from_fields(colors=[[64, 160, 255]], radii=[6.0]), static=True)
        rec.log("world/paths/target", rr.LineStrips3D.from_fields(colors=[[255, 140, 0]]), static=True)
        rec.log("world/paths/end_effector", rr.LineStrips3D.from_fields(colors=[[40, 200, 80]]), static=True)
        for entity, _, names in SERIES:
            rec.log(entity, rr.SeriesLines(names=list(names)), static=True)
        dof = log["q_arm_dot_cmd"].shape[1]
        rec.log("plots/commands/q_arm_dot", rr.SeriesLines(names=[f"joint{i + 1}" for i in range(dof)]), static=True)
        self._started = True

    def _log_geom(self, model, g: int) -> None:
        """One geom as a static shape under its body, in the body's frame."""
        rr = self.rr
        body = int(model.geom_bodyid[g])
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        color = [(np.clip(rgba, 0, 1) * 255).astype(np.uint8)]
        # mjtGeom: plane 0, hfield 1, sphere 2, capsule 3, ellipsoid 4, cylinder 5, box 6, mesh 7
        if kind == 0:
            shape = rr.Boxes3D(half_sizes=[[GROUND_HALF_SIZE, GROUND_HALF_SIZE, 1e-3]], colors=color,
                               fill_mode="solid")
        elif kind in (2, 4):
            half = [size[0]] * 3 if kind == 2 else size[:3]
            shape = rr.Ellipsoids3D(half_sizes=[half], colors=color, fill_mode="solid")
        elif kind == 3:
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                                  colors=color)
        elif kind == 5:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=color, fill_mode="solid")
        elif kind == 6:
            shape = rr.Boxes3D(half_sizes=[size[:3]], colors=color, fill_mode="solid")
        elif kind == 7:
            m = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            shape = rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                              triangle_indices=model.mesh_face[f0:f0 + nf], albedo_factor=color[0])
        else:
            return  # height fields: none in this model
        entity = f"world/bodies/{body_names(model)[body]}/geom_{g}" if body > 0 else f"world/static/geom_{g}"
        self.rec.log(entity, rr.Transform3D(translation=model.geom_pos[g], quaternion=xyzw(model.geom_quat[g])),
                     static=True)
        self.rec.log(entity, shape, static=True)

    def on_tick(self, world, log: dict, k: int, image: np.ndarray | None) -> None:
        rr, rec = self.rr, self.rec
        if not self._started:
            self._start(world, log)
        rec.set_time(TIMELINE, duration=float(log["t"][k]))
        d = world.data
        for b in range(1, len(self.bodies)):
            rec.log(f"world/bodies/{self.bodies[b]}",
                    rr.Transform3D(translation=d.xpos[b], quaternion=xyzw(d.xquat[b])))
        p_c, R_I_C = world.ground_truth.camera_pose()
        rec.log("world/camera", rr.Transform3D(translation=p_c, quaternion=matrix_to_xyzw(R_I_C)))
        if image is not None:
            rec.log("world/camera/image", rr.Image(image, color_model="RGB").compress(jpeg_quality=JPEG_QUALITY))
        px = detected_pixels(log, k)
        rec.log("world/camera/image/detected", rr.Points2D(px if px is not None else np.zeros((0, 2)),
                                                           colors=[[255, 230, 0]], radii=[4.0]))
        for name in ("h_o", "h_t"):
            uv = centroid_pixel(self.camera, log[name][k])
            rec.log(f"world/camera/image/{name}", rr.Points2D(np.zeros((0, 2)) if uv is None else [uv]))
        rec.log("world/paths/target", rr.LineStrips3D([self.traces["target"].update(log, k)]))
        rec.log("world/paths/end_effector", rr.LineStrips3D([self.traces["ee"].update(log, k)]))
        for entity, channel, _ in SERIES:
            rec.log(entity, rr.Scalars(np.atleast_1d(log[channel][k])))
        rec.log("plots/commands/q_arm_dot", rr.Scalars(log["q_arm_dot_cmd"][k]))
        self._ticks += 1
        if self._ticks % CHECK_EVERY == 0:
            self._flush()

    def _flush(self) -> None:
        """Wait until rerun's file sink has written what was logged; its failure (it only logs the
        cause, a full disk say, and stops) is an ``OSError`` naming the file and, where a test write
        beside it shows one, the cause."""
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            raise _write_error(self.path, exc) from None

    def close(self) -> None:
        try:
            self._flush()
        finally:
            self.rec.disconnect()


def _write_error(path: Path, exc: Exception) -> OSError:
    """The error of a sink that stopped writing ``path``: what writing a block beside it raises
    now (ENOSPC, EROFS, ...), or EIO with rerun's own words."""
    import errno
    import os

    probe = path.with_name(f".{path.name}.{os.getpid()}.probe")
    try:
        with open(probe, "wb") as f:
            f.write(b"\0" * 65536)
            f.flush()
            os.fsync(f.fileno())
    except OSError as found:
        return OSError(found.errno, found.strerror or str(found), str(path))
    finally:
        probe.unlink(missing_ok=True)
    return OSError(errno.EIO, f"rerun stopped writing the recording ({exc})", str(path))
