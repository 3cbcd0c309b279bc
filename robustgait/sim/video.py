"""Offscreen video (EGL, software GL on CPU) and the passive viewer of a MuJoCo run.

Video: ``mujoco.Renderer`` on an EGL context, small frames (320 x 240 by default) at 30 fps
with shadows, reflections and the skybox off (facts §12: 30 ms a frame instead of 200-400 ms
on Mesa llvmpipe), a camera that tracks the trunk. Frames go to an mp4 through ``imageio``
(with its ``imageio-ffmpeg`` plugin) or, failing that, an ``ffmpeg`` executable on the PATH.
:func:`check_video_writer` fails early, with one line naming what to install.

``MUJOCO_GL`` selects MuJoCo's GL backend when ``mujoco`` is first imported. The simulation
imports mujoco long before a video is requested, so :class:`VideoRecorder` sets
``MUJOCO_GL=egl`` (only when a video is requested) and, if mujoco had already bound another
backend, points the renderer's context class at the EGL one before creating the renderer.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np

from robustgait.errors import UserError

__all__ = [
    "VideoError",
    "VideoRecorder",
    "ViewerError",
    "PassiveViewer",
    "check_video_writer",
    "open_viewer",
]

FPS = 30
WIDTH, HEIGHT = 320, 240
CAMERA_DISTANCE_M = 1.3
"""The camera's distance for the A1 (12.453 kg); another robot's scales with its size, taken as
the cube root of its mass (a 25 kg Aliengo 1.64 m, a 127 kg HyQReal2 2.8 m)."""
A1_MASS_KG = 12.453
CAMERA_AZIMUTH_DEG = 135.0
CAMERA_ELEVATION_DEG = -20.0
VIEWER_SYNC_S = 1.0 / 60.0  # viewer refresh period in simulated time


class VideoError(UserError, ValueError):
    """A video that cannot be written (the message names the fix)."""


class ViewerError(UserError, ValueError):
    """The interactive viewer cannot open (the message names the fix)."""


def _writer_kind() -> str | None:
    if importlib.util.find_spec("imageio") and importlib.util.find_spec("imageio_ffmpeg"):
        return "imageio"
    if shutil.which("ffmpeg"):
        return "ffmpeg"
    return None


def check_video_writer(path: Path) -> str:
    """Check that an mp4 can be written to ``path``; returns the writer ('imageio'/'ffmpeg')."""
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise VideoError(f"--video {path}: the video must be an .mp4 file, e.g. run.mp4")
    if not path.parent.exists():
        raise VideoError(f"--video {path}: folder {path.parent} does not exist; create it first")
    kind = _writer_kind()
    if kind is None:
        raise VideoError(
            "cannot write mp4: install imageio with its ffmpeg plugin "
            "(pip install 'imageio[ffmpeg]') or put an ffmpeg executable on the PATH"
        )
    return kind


def _egl_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    os.environ["MUJOCO_GL"] = "egl"
    from mujoco.rendering.classic import gl_context

    try:
        from mujoco.egl import GLContext as EglContext
    except Exception as exc:  # noqa: BLE001 - any import failure means no EGL
        raise VideoError(f"offscreen rendering needs EGL (libEGL, PyOpenGL): {exc}") from None
    if getattr(gl_context, "GLContext", None) is not EglContext:
        gl_context.GLContext = EglContext
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # noqa: BLE001
        raise VideoError(f"offscreen rendering failed to start (MUJOCO_GL=egl): {exc}") from None


class _Sink:
    """An mp4 sink: imageio-ffmpeg writer, or an ffmpeg subprocess fed raw RGB frames."""

    def __init__(self, path: Path, kind: str, width: int, height: int) -> None:
        self.kind = kind
        if kind == "imageio":
            import imageio

            self._w = imageio.get_writer(str(path), fps=FPS, codec="libx264", macro_block_size=8)
        else:
            cmd = [
                shutil.which("ffmpeg") or "ffmpeg",
                "-loglevel", "error", "-y",
                "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
                "-r", str(FPS), "-i", "-",
                "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(path),
            ]  # fmt: skip
            self._p = subprocess.Popen(cmd, stdin=subprocess.PIPE)

    def write(self, frame: np.ndarray) -> None:
        if self.kind == "imageio":
            self._w.append_data(frame)
        else:
            assert self._p.stdin is not None
            self._p.stdin.write(np.ascontiguousarray(frame).tobytes())

    def close(self) -> None:
        if self.kind == "imageio":
            self._w.close()
        else:
            assert self._p.stdin is not None
            self._p.stdin.close()
            self._p.wait()


class VideoRecorder:
    """Renders a frame every 1/30 s of simulated time and writes the mp4 on :meth:`close`.

    Parameters
    ----------
    model : mujoco.MjModel
        The scene.
    path : Path
        Output ``.mp4``.
    width, height : int
        Frame size in pixels (the model's offscreen buffer grows to hold it).
    """

    def __init__(
        self, model: mujoco.MjModel, path: Path, width: int = WIDTH, height: int = HEIGHT
    ) -> None:
        self.path = Path(path)
        kind = check_video_writer(self.path)
        g = model.vis.global_  # the offscreen buffer must hold a frame: grow it if needed
        g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
        self.renderer = _egl_renderer(model, width, height)
        scene = self.renderer.scene
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            scene.flags[flag] = 0
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        scale = (float(model.body_subtreemass[max(trunk, 0)]) / A1_MASS_KG) ** (1.0 / 3.0)
        self.camera.distance = CAMERA_DISTANCE_M * scale
        self.camera.azimuth = CAMERA_AZIMUTH_DEG
        self.camera.elevation = CAMERA_ELEVATION_DEG
        self._sink = _Sink(self.path, kind, width, height)
        self._next_t = 0.0
        self.frames = 0

    def maybe_frame(self, data: mujoco.MjData, track_body: int) -> None:
        """Render and write a frame if 1/30 s of simulated time has passed since the last."""
        if data.time + 1e-9 < self._next_t:
            return
        self.camera.trackbodyid = track_body
        self.renderer.update_scene(data, self.camera)
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            self.renderer.scene.flags[flag] = 0
        self._sink.write(self.renderer.render())
        self.frames += 1
        self._next_t += 1.0 / FPS

    def close(self) -> None:
        self._sink.close()
        self.renderer.close()


class PassiveViewer:
    """MuJoCo's passive viewer, synchronised at 60 Hz of simulated time, paced to real time."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        import mujoco.viewer

        try:
            self._handle = mujoco.viewer.launch_passive(model, data)
        except Exception as exc:  # noqa: BLE001 - GLFW errors are plain RuntimeErrors
            raise ViewerError(f"the MuJoCo viewer could not open: {exc}") from None
        self._next_t = 0.0
        self._wall0 = time.perf_counter()

    def is_running(self) -> bool:
        return bool(self._handle.is_running())

    def pace(self, data: mujoco.MjData) -> None:
        if data.time + 1e-9 < self._next_t:
            return
        self._handle.sync()
        self._next_t += VIEWER_SYNC_S
        lag = data.time - (time.perf_counter() - self._wall0)
        if lag > 0:
            time.sleep(lag)

    def close(self) -> None:
        self._handle.close()


def open_viewer(model: mujoco.MjModel, data: mujoco.MjData) -> PassiveViewer:
    """The passive viewer, or a one-line :class:`ViewerError` when there is no display."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ViewerError(
            "no display available for --viewer (DISPLAY is not set); use --video FILE.mp4"
        )
    return PassiveViewer(model, data)
