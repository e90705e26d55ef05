"""An evaluation episode as a video (``vrmpo-eval --video``): MuJoCo tasks drawn by ``mujoco.Renderer``
from the episode's joint positions, classic control by gymnasium's own ``rgb_array`` drawing of the
episode's states. Written with imageio: MP4 through its ffmpeg plugin (imageio-ffmpeg), GIF through Pillow.

Rendering is headless: MuJoCo draws through EGL unless ``MUJOCO_GL`` says otherwise (``vrmpo-eval``
sets ``egl`` when it is unset; Mesa's EGL draws on a CPU with no GPU; ``MUJOCO_GL=osmesa`` uses OSMesa).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np

from vrmpo.config import ConfigError

FPS = 30  # at most: frames are skipped down to this rate of real time
SIZE = (240, 320)  # height, width of MuJoCo frames
FORMATS = (".mp4", ".gif")
CLASSIC_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "mountain_car": "MountainCar-v0",
               "pendulum": "Pendulum-v1"}


class RenderError(ConfigError):
    """A video that cannot be made here: a missing library, a format or env that has no renderer."""


def check(path: Path, env_name: str) -> None:
    """Raises ``RenderError`` before any work if ``path`` cannot be written for ``env_name``'s episodes."""
    from vrmpo import envs

    if path.suffix.lower() not in FORMATS:
        raise RenderError(f"--video {path}: the name must end in {' or '.join(FORMATS)}")
    if env_name not in CLASSIC_IDS and env_name not in envs.MUJOCO:
        raise RenderError(f"--video: env={env_name} has no renderer; videos are of the MuJoCo and classic "
                          f"control tasks")
    if path.suffix.lower() == ".mp4":
        _need("imageio_ffmpeg", "an MP4 video needs the imageio-ffmpeg package: pip install 'vrmpo[video]', "
                                "or write a .gif")
    if env_name in CLASSIC_IDS:
        _need("pygame", "classic control is drawn by gymnasium with pygame: pip install 'vrmpo[video]'")


def _need(module: str, message: str) -> None:
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise RenderError(message)


def stride(fps: float) -> tuple[int, float]:
    """(keep every n-th frame, the video's frame rate) for an episode of ``fps`` steps per second."""
    n = max(1, math.ceil(fps / FPS))
    return n, fps / n


def mujoco_frames(model, qpos: np.ndarray, size=SIZE) -> list[np.ndarray]:
    """Frames [H, W, 3] uint8 of ``model`` at each of qpos [T, nq], from a camera that follows the torso
    (gymnasium's MuJoCo view: body 1 tracked from 3 units, 20 degrees above)."""
    import mujoco

    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance = 3.0 if model.stat.extent < 5 else model.stat.extent
    camera.elevation = -20.0
    camera.azimuth = 90.0
    frames = []
    try:
        with mujoco.Renderer(model, *size) as renderer:
            for q in qpos:
                data.qpos[:] = q
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                frames.append(renderer.render().copy())
    except Exception as error:  # noqa: BLE001  (no OpenGL context: say which backend failed and the way out)
        raise RenderError(f"MuJoCo could not render with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} "
                          f"({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}); "
                          f"EGL needs libEGL (Debian: libegl1, libegl-mesa0), OSMesa needs libosmesa6 with "
                          f"MUJOCO_GL=osmesa") from None
    return frames


def classic_frames(env_name: str, states) -> list[np.ndarray]:
    """gymnasium's drawing of each gymnax state (``states``: the env state pytree, leaves [T])."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import gymnasium

    env = gymnasium.make(CLASSIC_IDS[env_name], render_mode="rgb_array")
    env.reset(seed=0)
    inner = env.unwrapped
    fields = {"cartpole": ("x", "x_dot", "theta", "theta_dot"),
              "acrobot": ("joint_angle1", "joint_angle2", "velocity_1", "velocity_2"),
              "mountain_car": ("position", "velocity"), "pendulum": ("theta", "theta_dot")}[env_name]
    columns = np.stack([np.asarray(getattr(states, f), np.float64) for f in fields], axis=1)
    frames = []
    for t, row in enumerate(columns):
        inner.state = row
        if env_name == "pendulum":
            inner.last_u = float(np.asarray(states.last_u)[t])
        frames.append(env.render())
    env.close()
    return frames


def write(path: Path, frames: list[np.ndarray], fps: float) -> Path:
    """Writes ``frames`` to ``path`` (.mp4 or .gif) atomically."""
    import imageio.v3 as iio

    from vrmpo.results import atomic

    with atomic(path) as tmp, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)  # ffmpeg's subprocess
        if path.suffix.lower() == ".gif":
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, np.stack(frames), extension=".mp4", plugin="FFMPEG", fps=fps,
                        macro_block_size=1)
    return path
