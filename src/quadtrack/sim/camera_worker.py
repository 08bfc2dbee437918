"""The onboard camera's frames rendered, noised and detected on threads of their own.

Where the camera delivers a frame no earlier than the next servo tick (``CameraTiming.latency >
0``: the frame exposed at tick k arrives at the earliest at tick k + 1), nothing in the loop needs
frame k's pixels during tick k.  :class:`CameraWorker` then takes the scene at the exposure (a
:class:`Capture`: the positions ``qpos`` and the target carrier's mocap pose, copied on the
loop's thread) and, on a render thread, recomputes the positional state from it
(``mj_fwdPosition`` on its own ``MjData``) and renders it with its own renderer (an OpenGL context
is current on one thread only, so the worker makes its own); a second thread then adds the
frame's pixel noise (``sensor_models.PixelNoise``, a stream per frame, so which thread draws it,
and when, changes nothing) and runs the detector given (``detect``, the servo's), while the next
frame renders and physics and the controllers run on.  The loop waits for the frame only when
it is delivered (:meth:`PendingFrame.result`).

What makes it the same as rendering in the loop: ``mjv_updateScene`` reads only the positional
state (body, geom, camera and light poses), which ``mj_fwdPosition`` computes from ``qpos`` and
the mocap poses exactly as the loop's ``mj_step1`` did; the model is never changed during a run;
the camera's other random draws (jitter, drops) stay on the loop's thread in their order
(``MujocoWorld.read_camera``).  MuJoCo's bindings release the GIL inside ``mjv_updateScene``,
``mjr_render`` and ``mjr_readPixels`` (``Def`` in the bindings' ``functions.h`` wraps every call
in ``gil_scoped_release``), and OpenCV's calls release it too, so a thread is enough: the worker's
rendering and the loop's Python run on separate cores.

The worker keeps what it spent (``seconds``: ``render``, ``noise``, ``detect``, wall clock on its
threads; ``render_cpu``, ``post_cpu``: its two threads' CPU time, without the renderer's own
rasterising threads) and the loop's waits for it (``wait``), for ``bench closed-loop``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from quadtrack.state import CameraFrame


@dataclass(frozen=True)
class DetectedFrame(CameraFrame):
    """A frame the worker has already run the servo's detector on.

    Attributes (beyond ``CameraFrame``'s): detected_by: the detector; detected: what
    ``detected_by.detect(image)`` returned (feature pixels (m, 2), or None).
    """

    detected_by: object = None
    detected: np.ndarray | None = None


@dataclass(frozen=True)
class Capture:
    """The scene at one exposure: time ``t`` (s), the frame's index ``k`` (its noise stream),
    ``qpos`` (nq,), ``mocap_pos`` (nmocap, 3) m and ``mocap_quat`` (nmocap, 4), copies."""

    t: float
    k: int
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray

    @classmethod
    def of(cls, data, k: int) -> Capture:
        """The capture of ``data`` (an ``MjData``) now, frame index ``k``."""
        return cls(float(data.time), int(k), data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy())


class PendingFrame:
    """A frame being made on the worker: :meth:`result` waits for it."""

    def __init__(self, future: Future, worker: CameraWorker) -> None:
        self._future, self._worker = future, worker

    def result(self) -> CameraFrame:
        """The frame (waits for the worker; an exception raised there is raised here)."""
        if not self._future.done():
            t0 = time.perf_counter()
            self._future.result()
            self._worker.seconds["wait"] += time.perf_counter() - t0
            self._worker.waits += 1
        return self._future.result()


class CameraWorker:
    """Two threads that make the onboard frames of a ``MujocoWorld`` (module docstring), one
    stage each, so that frame k is noised and detected while frame k + 1 renders: the ``render``
    thread (the scene from the capture, the renderer's calls) and the ``post`` thread (pixel noise,
    detection).  Each stage takes its frames in the order submitted.

    Args:
        mujoco: the ``mujoco`` module.  model: the world's ``MjModel`` (read only).
        render: ``(renderer, data) -> image`` (h, w, 3) uint8: the world's onboard render from a
            renderer and an ``MjData``.
        make_renderer: ``() -> renderer``, called on the render thread.
        noise: ``(image, k) -> image`` (the frame's pixel noise), or None for none.
    """

    def __init__(self, mujoco, model, render: Callable, make_renderer: Callable,
                 noise: Callable[[np.ndarray, int], np.ndarray] | None = None) -> None:
        self.mujoco, self.model = mujoco, model
        self._render, self._make_renderer, self._noise = render, make_renderer, noise
        self._detect: Callable[[np.ndarray], object] | None = None
        self._detector = None
        self._data = mujoco.MjData(model)
        self._renderer = None  # made and used on the render thread only
        self._render_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="quadtrack-render")
        self._post_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="quadtrack-frame")
        self.seconds = {"render": 0.0, "noise": 0.0, "detect": 0.0, "wait": 0.0, "render_cpu": 0.0,
                        "post_cpu": 0.0}
        self.frames = self.waits = 0

    def detect_with(self, detector) -> None:
        """Run ``detector.detect`` on every frame the worker makes; the frame then carries the result
        (a :class:`DetectedFrame` whose ``detected_by`` is ``detector``).  The method is taken now: a
        timing wrapper put on the detector later (``sim.stage_clock``) stays on the loop's thread."""
        self._detector, self._detect = detector, detector.detect

    def submit(self, capture: Capture) -> PendingFrame:
        """Start making the frame of ``capture``."""
        rendered = self._render_pool.submit(self._render_stage, capture)
        return PendingFrame(self._post_pool.submit(self._post_stage, capture, rendered), self)

    def _render_stage(self, capture: Capture) -> np.ndarray:
        mj, d = self.mujoco, self._data
        c0, t0 = time.thread_time(), time.perf_counter()
        if self._renderer is None:
            self._renderer = self._make_renderer()
        d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = capture.qpos, capture.mocap_pos, capture.mocap_quat
        d.time = capture.t
        mj.mj_fwdPosition(self.model, d)
        image = self._render(self._renderer, d)
        self.seconds["render"] += time.perf_counter() - t0
        self.seconds["render_cpu"] += time.thread_time() - c0
        return image

    def _post_stage(self, capture: Capture, rendered: Future) -> CameraFrame:
        image = rendered.result()
        c0, t1 = time.thread_time(), time.perf_counter()
        if self._noise is not None:
            image = self._noise(image, capture.k)
        t2 = time.perf_counter()
        frame = CameraFrame(capture.t, image)
        if self._detect is not None:
            frame = DetectedFrame(capture.t, image, self._detector, self._detect(image))
        s = self.seconds
        s["noise"] += t2 - t1
        s["detect"] += time.perf_counter() - t2
        s["post_cpu"] += time.thread_time() - c0
        self.frames += 1
        return frame

    def drain(self) -> None:
        """Wait until every frame submitted so far is made (their exceptions are the frames')."""
        self._render_pool.submit(lambda: None).result()
        self._post_pool.submit(lambda: None).result()

    def close(self) -> None:
        """Finish the frames in flight, release the renderer's OpenGL context and end the threads."""
        def release() -> None:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

        try:
            self.drain()
            self._render_pool.submit(release).result()
        finally:
            self._render_pool.shutdown(wait=True)
            self._post_pool.shutdown(wait=True)
