"""``rgb_array`` frames of an environment through the package's off-screen renderer.

The frames are :func:`flexjoint_mj.video.render_frames`'s, of the scene of
:func:`flexjoint_mj.filming.scene_model`: the arm at the true state, the ghost arm at
the reference, a caption with the time and the tracking error. One renderer serves
many frames: a stream of :data:`FRAMES_PER_STREAM` rows is filled one pose at a time
as frames are asked for (the stream renders lazily), then a new stream starts.
"""

from __future__ import annotations

from collections.abc import Generator, Iterator

import numpy as np

from flexjoint_mj.video import VideoSettings, render_frames

__all__ = ["EnvCamera", "FRAMES_PER_STREAM"]

FRAMES_PER_STREAM = 4096


class EnvCamera:
    """Render poses of the arm one frame at a time.

    Parameters
    ----------
    params : PlantParams
        The plant whose geometry is drawn.
    size : tuple of int
        ``(width, height)`` of a frame, pixels.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits, as simulated.
    """

    def __init__(self, params, size: tuple[int, int], rotor_mount: str = "base") -> None:
        from flexjoint_mj.filming import scene_model
        from flexjoint_mj.plant import build_spec

        if rotor_mount == "base":
            self.model = scene_model(params)
        else:
            self.model = build_spec(params, scene=True, rotor_mount=rotor_mount).compile()
        width, height = size
        self.settings = VideoSettings(width=width, height=height)
        self._frames: Iterator[np.ndarray] | None = None
        self._row = FRAMES_PER_STREAM
        self._last = np.zeros(10)  # the pose shown when a state is not finite

    def frame(self, state: np.ndarray, q_ref: np.ndarray, time_s: float) -> np.ndarray:
        """Return the frame of the plant ``state`` (10,) beside the reference ``q_ref`` (2,)."""
        from flexjoint_mj.plant import qpos_from_state

        if self._row >= FRAMES_PER_STREAM:
            self.close()
            nq = self.model.nq
            self._qpos = np.zeros((FRAMES_PER_STREAM, nq))
            self._ghost = np.zeros((FRAMES_PER_STREAM, nq))
            self._captions = [""] * FRAMES_PER_STREAM
            self._frames = iter(render_frames(self.model, self._qpos, ghost_qpos=self._ghost,
                                              captions=self._captions, settings=self.settings))
            self._row = 0
        frames = self._frames
        state = np.array(state, dtype=float)
        if not np.all(np.isfinite(state)):
            state = self._last
        self._last = state
        ghost = state.copy()
        ghost[0:2] = q_ref
        row = self._row
        self._qpos[row] = qpos_from_state(self.model, state)
        self._ghost[row] = qpos_from_state(self.model, ghost)
        error = np.asarray(q_ref) - state[0:2]
        self._captions[row] = f"t = {time_s:5.3f} s   e = ({error[0]:+.4f}, {error[1]:+.4f}) rad"
        self._row += 1
        return next(frames)

    def close(self) -> None:
        """Release the renderer (a later frame makes a new one)."""
        if isinstance(self._frames, Generator):  # the stream's generator holds the renderer
            self._frames.close()
        self._frames = None
        self._row = FRAMES_PER_STREAM
