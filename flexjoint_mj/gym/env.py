"""The single Gymnasium environment: one flexible-joint arm driven by its motor voltages.

One episode is one run of a scenario: ``reset`` starts at the scenario's initial state
(of the plant drawn for it, with ``plant_error``), each ``step`` holds the action's
voltages for one control period, and the episode is truncated at the scenario's end or
terminated where the arm diverges. docs/gym.md describes the spaces, the reward and
``info``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flexjoint_mj.gym.engine import EnvBatch
from flexjoint_mj.gym.kernels import G_CLIPPED, G_ERROR_SUM, G_MAX1, G_MAX2, G_TV1, G_TV2
from flexjoint_mj.gym.settings import EnvSettings, env_settings

__all__ = ["FlexJointEnv", "observation_space", "action_space"]


def observation_space(settings: EnvSettings) -> spaces.Box:
    """Return one environment's observation space (float64: encoder counts need it)."""
    size = len(settings.observation_fields)
    return spaces.Box(-np.inf, np.inf, (size,), dtype=np.float64)


def action_space(settings: EnvSettings) -> spaces.Box:
    """Return one environment's action space: both motor voltages within the plant's limit."""
    limit = settings.plant_params.voltage_limit
    return spaces.Box(-limit, limit, (2,), dtype=np.float64)


def checked_actions(action: Any, count: int) -> np.ndarray:
    """Return ``action`` as ``(count, 2)`` float64 volts, refusing wrong shapes and NaN."""
    actions = np.asarray(action, dtype=np.float64)
    expected = (2,) if count == 1 else (count, 2)
    if actions.shape != expected:
        raise ValueError(f"action has shape {actions.shape}: give {expected} motor voltages, V")
    if not np.all(np.isfinite(actions)):
        raise ValueError(f"action {actions.tolist()!r} is not finite: give voltages in V")
    return actions.reshape(count, 2)


def _one_action(action: Any) -> np.ndarray:
    """:func:`checked_actions` of one environment, without numpy's reductions."""
    actions = np.asarray(action, dtype=np.float64)
    if actions.shape != (2,):
        return checked_actions(actions, 1)[0]  # raises, naming the shape
    if not (math.isfinite(actions[0]) and math.isfinite(actions[1])):
        raise ValueError(f"action {actions.tolist()!r} is not finite: give voltages in V")
    return actions


class FlexJointEnv(gym.Env):
    """The two-link flexible-joint robot as a Gymnasium environment.

    Parameters
    ----------
    scenario : str or Scenario
        ``"setpoint"``, ``"tracking"`` (default), ``"sine"``, or a Scenario.
    plant : {"mujoco", "analytic"}
        MuJoCo with the motor-electrics layer, or the reduced model, both compiled.
    sensors : str or SensorSettings
        ``"ideal"`` (default), ``"realistic"``, a sensor-file path or settings.
    delay_s : float
        Transport delay of the measurement, s.
    disturbance : float
        The paper's pulse-train amplitude added to each motor voltage, V.
    plant_params : PlantParams or str, optional
        The nominal plant or a plant-file path.
    model_params : PlantParams or str, optional
        The model of the observation's feed-forward or a plant-file path (default the
        paper's plant, whatever ``plant_params`` is).
    plant_error : float
        Relative spread of the plant drawn at each reset (0: the nominal plant).
    rotor_mount : {"base", "link"}
        Where rotor 2 sits.
    render_mode : {None, "rgb_array"}
        What :meth:`render` returns.
    feedforward : bool or str
        Whether the observation carries the feed-forward voltages of ``model_params``.
    reward : RewardWeights or dict, optional
        The reward's weights.
    limits : TerminationLimits or dict, optional
        Where an episode terminates.
    integrator : {"auto", "ark", "rk4"}
        The plant's integrator.
    plant_error_fields : sequence of str, optional
        The constants ``plant_error`` draws (default the study's).
    render_size : tuple of int
        ``(width, height)`` of a frame, pixels.
    duration_s : float, optional
        The episode's length, s (default the scenario's).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(self, scenario="tracking", *, plant="mujoco", sensors="ideal", delay_s=0.0,
                 disturbance=0.0, plant_params=None, plant_error=0.0, rotor_mount="base",
                 render_mode=None, feedforward=False, reward=None, limits=None,
                 integrator="auto", plant_error_fields=None, render_size=(320, 240),
                 duration_s=None, model_params=None) -> None:
        extra = {} if plant_error_fields is None else {"plant_error_fields": plant_error_fields}
        self.settings = env_settings(
            scenario, plant=plant, sensors=sensors, delay_s=delay_s, disturbance=disturbance,
            plant_params=plant_params, model_params=model_params, plant_error=plant_error,
            rotor_mount=rotor_mount,
            integrator=integrator, feedforward=feedforward, reward=reward, limits=limits,
            render_mode=render_mode, render_size=render_size, duration_s=duration_s, **extra)
        self._batch = EnvBatch(self.settings, 1, parallel=False)
        self.observation_space = observation_space(self.settings)
        self.action_space = action_space(self.settings)
        self.render_mode = render_mode
        period = self.settings.scenario.control_period_s
        # Every step is one control period; a video plays in real time at this rate.
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / period)))
        self._reset_flag = np.ones(1, dtype=np.bool_)
        self._ended = True
        self._camera = None

    @property
    def observation_fields(self) -> tuple[str, ...]:
        """The observation's column names, in order."""
        return self.settings.observation_fields

    @property
    def plant_params(self):
        """The plant simulated in the current episode (drawn at reset with ``plant_error``)."""
        return self._batch.plants[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` reseeds the plant draw and the sensor noise.

        Parameters
        ----------
        seed : int, optional
            Seed of the environment's generator (as every Gymnasium environment).
        options : dict, optional
            Unused; no option is known.

        Returns
        -------
        observation : ndarray
        info : dict
        """
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options {sorted(options)!r}: the environment takes none")
        batch = self._batch
        batch.rngs[0] = self.np_random
        batch.run(self._reset_flag)
        self._ended = False
        return batch.obs[0].copy(), self._info()

    def step(self, action):
        """Hold the action's voltages for one control period.

        Parameters
        ----------
        action : array_like, shape (2,)
            Motor voltages, V; the plant applies ``clip(action + disturbance, ±limit)``.

        Returns
        -------
        observation, reward, terminated, truncated, info
        """
        if self._ended:
            raise RuntimeError("the episode has ended (or not started): call reset() first")
        batch = self._batch
        batch.action[0] = _one_action(action)
        batch.run(batch.no_reset)
        terminated, truncated = bool(batch.flags[0, 0]), bool(batch.flags[0, 1])
        self._ended = terminated or truncated
        return (batch.obs[0].copy(), float(batch.reward[0]), terminated, truncated,
                self._info())

    def _info(self) -> dict[str, Any]:
        # Built by hand, not from EnvBatch.metrics: a step of one environment takes some
        # 20 µs, and the general path's slicing would double it.
        batch = self._batch
        figures = batch.figures[0]
        k = int(batch.sample[0])
        info = {"state": batch.memory[0, 0:10].copy(), "voltage": batch.applied[0].copy(),
                "mrse": float(figures[G_ERROR_SUM]) / (k + 1),
                "total_variation": figures[G_TV1:G_TV2 + 1].copy(),
                "clipped_periods": int(figures[G_CLIPPED]),
                "max_abs_error": figures[G_MAX1:G_MAX2 + 1].copy(),
                "time_s": k * batch.period_s, "sample": k}
        if batch.noisy:
            info["noise_seed"] = int(batch.noise_seeds[0])
        return info

    def render(self):
        """Return the current frame, ``(height, width, 3)`` uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; give render_mode='rgb_array'")
            return None
        batch = self._batch
        if self._camera is None:
            self._camera = _camera(self.settings, self.plant_params)
        k = int(batch.sample[0])
        return self._camera.frame(batch.memory[0, 0:10], batch.reference[k, 0:2],
                                  k * batch.period_s)

    def close(self) -> None:
        """Release the renderer."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        super().close()


def _camera(settings: EnvSettings, params):
    from flexjoint_mj.gym.render import EnvCamera

    return EnvCamera(params, settings.render_size, settings.rotor_mount)


