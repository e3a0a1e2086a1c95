"""Off-screen MP4 video of a recorded trajectory, rendered by MuJoCo.

The arm is drawn from recorded joint positions (any plant's trajectory can be
filmed: only the MuJoCo model's geometry is used). A semi-transparent ghost arm
shows the desired pose, and a text line shows time and tracking error. Frames are
sampled at a fixed video rate in simulated time (real time at the default 30 fps),
rendered with :class:`mujoco.Renderer` through the backend chosen when the first
frame is rendered (``MUJOCO_GL``, or EGL, then OSMesa: :mod:`flexjoint_mj._gl`), and
encoded to H.264 by mediapy with the
ffmpeg binary shipped by imageio-ffmpeg, so no system package is needed.

Nothing here runs unless a video is asked for: the simulation never pays for it.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Sequence

import numpy as np

from flexjoint_mj import _gl
from flexjoint_mj._gl import RenderingUnavailable
from flexjoint_mj.atomic import atomic_path

__all__ = [
    "VideoSettings",
    "RenderingUnavailable",
    "frame_sample_indices",
    "render_frames",
    "write_mp4",
]


@dataclasses.dataclass(frozen=True)
class VideoSettings:
    """How a trajectory is filmed.

    Attributes
    ----------
    fps : float
        Frames per second of simulated time (video plays in real time).
    width, height : int
        Frame size in pixels (even numbers, for H.264's 4:2:0 chroma).
    camera : str
        Name of the camera in the scene model.
    ghost_alpha : float
        Opacity of the desired-pose ghost arm, in (0, 1].
    crf : float
        H.264 constant rate factor; higher is smaller and blurrier (28 keeps a
        10 s clip of this scene well under 1 MB).
    """

    fps: float = 30.0
    width: int = 640
    height: int = 480
    camera: str = "side"
    ghost_alpha: float = 0.3
    crf: float = 28.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"video fps = {self.fps!r}: must be a positive number")
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 16 or value % 2:
                raise ValueError(
                    f"video {name} = {value!r}: must be an even whole number >= 16"
                )
        if not 0.0 < self.ghost_alpha <= 1.0:
            raise ValueError(f"ghost_alpha = {self.ghost_alpha!r}: must be in (0, 1]")
        if not 0.0 <= self.crf <= 51.0:
            raise ValueError(f"crf = {self.crf!r}: H.264 accepts 0 to 51")


def frame_sample_indices(time_s: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the trajectory samples shown in each video frame.

    Frame j shows simulated time j / fps for j = 0 .. floor(duration * fps), so a
    10 s trajectory at 30 fps gives 301 frames, the first at t = 0 and the last at
    t = 10 s. Each frame shows the latest sample at or before its time (sample
    times are the control instants, finer than the frame period).

    Parameters
    ----------
    time_s : ndarray
        (N,) increasing sample times, s, starting at 0.
    fps : float
        Frames per second.

    Returns
    -------
    (F,) int array of sample indices.
    """
    time_s = np.asarray(time_s, dtype=float)
    if time_s.ndim != 1 or time_s.size == 0:
        raise ValueError("time_s must be a non-empty 1-D array of sample times")
    duration_s = time_s[-1] - time_s[0]
    # The tolerance keeps a duration like 10.000000000002 s from losing its last frame.
    frame_count = int(np.floor(duration_s * fps + 1e-9)) + 1
    frame_times_s = time_s[0] + np.arange(frame_count) / fps
    indices = np.searchsorted(time_s, frame_times_s + 1e-9, side="right") - 1
    return np.clip(indices, 0, time_s.size - 1)


def render_frames(
    model,
    qpos: np.ndarray,
    *,
    ghost_qpos: np.ndarray | None = None,
    captions: Sequence[str] | None = None,
    settings: VideoSettings | None = None,
    ghost_geom_group: int | None = None,
) -> FrameStream:
    """Return an iterable over the rendered RGB frames, one per row of ``qpos``.

    Parameters
    ----------
    model : mujoco.MjModel
        Mujoco.MjModel of the scene (with the named camera).
    qpos : ndarray
        (F, nq) joint positions of the arm in each frame.
    ghost_qpos : ndarray or None
        (F, nq) positions of the desired-pose ghost, or None for no ghost.
    captions : sequence of str or None
        F text lines drawn in the top-left corner, or None.
    settings : VideoSettings or None
        Frame size, camera and ghost opacity (default :class:`VideoSettings`).
    ghost_geom_group : if given, only geoms of this group are drawn for the ghost
        (for example the links without the rotors).

    Returns
    -------
    A :class:`FrameStream`; iterating yields ``(height, width, 3)`` uint8 arrays.
    """
    return FrameStream(
        model, qpos, ghost_qpos, captions, settings or VideoSettings(), ghost_geom_group
    )


class FrameStream:
    """Frames rendered lazily, so a long video never sits in memory whole."""

    def __init__(self, model, qpos, ghost_qpos, captions, settings, ghost_geom_group):
        self.model = model
        self.qpos = np.asarray(qpos, dtype=float)
        if self.qpos.ndim != 2 or self.qpos.shape[1] != model.nq:
            raise ValueError(
                f"qpos has shape {self.qpos.shape}; expected (frames, {model.nq})"
            )
        self.ghost_qpos = None if ghost_qpos is None else np.asarray(ghost_qpos, float)
        if self.ghost_qpos is not None and self.ghost_qpos.shape != self.qpos.shape:
            raise ValueError(
                f"ghost_qpos has shape {self.ghost_qpos.shape}; expected {self.qpos.shape}"
            )
        if captions is not None and len(captions) != len(self.qpos):
            raise ValueError(f"{len(captions)} captions for {len(self.qpos)} frames")
        self.captions = captions
        self.settings = settings
        self.ghost_geom_group = ghost_geom_group
        if settings.camera not in _camera_names(model):
            raise ValueError(
                f"camera {settings.camera!r} not in the model; it has "
                f"{', '.join(_camera_names(model)) or 'no named cameras'}"
            )

    def __len__(self) -> int:
        return len(self.qpos)

    def __iter__(self):
        import mujoco

        model, settings = self.model, self.settings
        _gl.backend_class()  # a missing or invalid MUJOCO_GL: one line, not a traceback
        try:
            renderer = mujoco.Renderer(model, settings.height, settings.width)
        except RenderingUnavailable:
            raise
        except Exception as error:  # GL context creation fails with assorted types.
            backend = os.environ.get("MUJOCO_GL") or "the default backend"
            detail = " ".join(str(error).split())
            raise RenderingUnavailable(
                f"cannot render with MUJOCO_GL={backend}: {detail}; "
                + _gl.missing_backend_message()
            ) from None
        data = mujoco.MjData(model)
        ghost = mujoco.MjData(model) if self.ghost_qpos is not None else None
        option = mujoco.MjvOption()
        if self.ghost_geom_group is not None:
            option.geomgroup[:] = 0
            option.geomgroup[self.ghost_geom_group] = 1
        perturb = mujoco.MjvPerturb()
        font = _caption_font(settings.height)
        try:
            for index in range(len(self.qpos)):
                data.qpos[:] = self.qpos[index]
                # Geom poses, then camera and light poses (mj_camlight), no dynamics.
                mujoco.mj_kinematics(model, data)
                mujoco.mj_camlight(model, data)
                renderer.update_scene(data, camera=settings.camera)
                if ghost is not None:
                    ghost.qpos[:] = self.ghost_qpos[index]
                    mujoco.mj_kinematics(model, ghost)
                    scene = renderer.scene
                    first = scene.ngeom
                    mujoco.mjv_addGeoms(
                        model, ghost, option, perturb,
                        mujoco.mjtCatBit.mjCAT_DYNAMIC, scene,
                    )
                    for slot in range(first, scene.ngeom):
                        scene.geoms[slot].rgba[3] = settings.ghost_alpha
                # render() reuses its buffer: copy before the next frame overwrites it.
                frame = renderer.render().copy()
                if self.captions is not None:
                    _draw_caption(frame, self.captions[index], font)
                yield frame
        finally:
            renderer.close()


def write_mp4(frames, path: str | os.PathLike, fps: float, *, crf: float = 28.0) -> int:
    """Encode frames to an H.264 MP4 at ``path`` and return the frame count.

    The file appears only when complete: frames go to a temporary file in the same
    directory, renamed over ``path`` at the end, so an interruption or an error
    leaves no half-written video.

    Parameters
    ----------
    frames : iterable of ndarray
        Iterable of (height, width, 3) uint8 arrays, all the same size.
    path : path-like
        Output file, ending in ``.mp4``.
    fps : float
        Frame rate written into the file.
    crf : float
        H.264 constant rate factor.
    """
    import imageio_ffmpeg
    import mediapy

    path = pathlib.Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video path {str(path)!r} must end in .mp4")
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    path.parent.mkdir(parents=True, exist_ok=True)
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise ValueError("no frames to write")
    count = 0
    with atomic_path(path) as temporary, \
            mediapy.VideoWriter(temporary, shape=first.shape[:2], fps=fps, crf=crf) as writer:
            writer.add_image(first)
            count = 1
            for frame in iterator:
                writer.add_image(frame)
                count += 1
    return count


def _camera_names(model) -> list[str]:
    from flexjoint_mj import _gl

    _gl.import_mujoco()
    import mujoco

    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or ""
        for i in range(model.ncam)
    ]


def _caption_font(height: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=max(10, height // 28))


def _draw_caption(frame: np.ndarray, text: str, font) -> None:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    margin = max(4, frame.shape[0] // 60)
    box = draw.textbbox((margin, margin), text, font=font)
    draw.rectangle(
        (box[0] - margin // 2, box[1] - margin // 2, box[2] + margin // 2, box[3] + margin // 2),
        fill=(0, 0, 0),
    )
    draw.text((margin, margin), text, font=font, fill=(255, 255, 255))
    frame[...] = np.asarray(image)

