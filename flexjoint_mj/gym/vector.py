"""N environments stepped in one compiled call: the vector entry point of the ids.

``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds a
:class:`FlexJointVectorEnv`: the N environments are rows of one
:class:`~flexjoint_mj.gym.engine.EnvBatch`, stepped (and reset) by one numba call
parallel over environments, on the twin or on MuJoCo. Environment ``i`` is the single
environment seeded with ``seed + i``: same draws, same noise, the same numbers.

Autoreset is Gymnasium 1.x's default, next step: the step after an environment
terminated or was truncated resets it (drawing its next plant) and returns its first
observation with reward 0, ``terminated`` and ``truncated`` False, ignoring its action.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flexjoint_mj.gym.engine import EnvBatch
from flexjoint_mj.gym.env import action_space, checked_actions, observation_space
from flexjoint_mj.gym.settings import env_settings

__all__ = ["FlexJointVectorEnv", "PARALLEL_MIN_ENVS"]

PARALLEL_MIN_ENVS = 512
"""From this many environments on, the default steps them on all of numba's threads.

Measured on two cores: at 96 environments the thread pool's wake-up and barrier cost as
much as the second thread gains on an idle machine, and many times the step itself on a
loaded one (GNU OpenMP's spinning threads); at 4096 the parallel step is 1.5 times
faster even on a loaded machine.
"""


class FlexJointVectorEnv(VectorEnv):
    """N flexible-joint arms, one compiled step for all of them.

    Parameters
    ----------
    num_envs : int
        N, the number of environments (>= 1).
    scenario : str or Scenario
        As :class:`~flexjoint_mj.gym.FlexJointEnv`.
    threads : int, optional
        Threads that step the environments: 1 steps them in the calling thread, more
        (up to numba's thread count) in parallel. Default: all of numba's threads from
        :data:`PARALLEL_MIN_ENVS` environments on, the calling thread below (where
        waking the thread pool costs more than it saves).
    **options
        Every other keyword of :class:`~flexjoint_mj.gym.FlexJointEnv` (``plant``,
        ``sensors``, ``delay_s``, ``disturbance``, ``plant_params``, ``model_params``,
        ``plant_error``, ``rotor_mount``, ``feedforward``, ``reward``, ``limits``,
        ``integrator``, ``plant_error_fields``, ``duration_s``); ``render_mode`` must be
        None (render a single environment).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario="tracking", *, threads: int | None = None,
                 **options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: give a whole number of environments >= 1")
        available = numba.config.NUMBA_NUM_THREADS
        if threads is not None and (isinstance(threads, bool)
                                    or not isinstance(threads, (int, np.integer))
                                    or not 1 <= threads <= available):
            raise ValueError(f"threads = {threads!r}: give a whole number from 1 to {available} "
                             "(numba's thread count), or None")
        if threads is None:
            threads = available if num_envs >= PARALLEL_MIN_ENVS else 1
        if options.get("render_mode") is not None:
            raise ValueError("the vector environment does not render: make a single environment "
                             "(gymnasium.make) with render_mode='rgb_array' to film one")
        options.pop("render_mode", None)
        if options.get("plant_error_fields") is None:
            options.pop("plant_error_fields", None)
        self.settings = env_settings(scenario, **options)
        self.num_envs = int(num_envs)
        self._batch = EnvBatch(self.settings, self.num_envs, parallel=threads > 1,
                               threads=threads)
        self.single_observation_space = observation_space(self.settings)
        self.single_action_space = action_space(self.settings)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._mask = np.ones(self.num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._started = False

    @property
    def observation_fields(self) -> tuple[str, ...]:
        """The observation's column names, in order."""
        return self.settings.observation_fields

    @property
    def plant_params(self) -> tuple:
        """The plant each environment simulates in its current episode."""
        return tuple(self._batch.plants)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None):
        """Reset every environment; environment ``i`` is seeded with ``seed + i``.

        Parameters
        ----------
        seed : int or list, optional
            One seed (environment ``i`` gets ``seed + i``) or one per environment.
        options : dict, optional
            Unused; no option is known.

        Returns
        -------
        observations : ndarray, shape (N, D)
        infos : dict
        """
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        if options:
            raise ValueError(f"reset options {sorted(options)!r}: the environment takes none")
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments: give one "
                                 "seed, or exactly one per environment")
        batch = self._batch
        for i, value in enumerate(seeds):
            if value is not None or batch.rngs[i] is None:
                batch.rngs[i] = seeding.np_random(value)[0]
        batch.run(self._all)
        self._autoreset[:] = False
        self._started = True
        return batch.obs.copy(), self._infos()

    def step(self, actions):
        """Step every environment (resetting those that ended at the previous step).

        Parameters
        ----------
        actions : array_like, shape (N, 2)
            Motor voltages, V.

        Returns
        -------
        observations, rewards, terminations, truncations, infos
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        batch = self._batch
        batch.action[:] = checked_actions(actions, self.num_envs)
        reset = self._autoreset.copy()
        batch.run(reset)
        terminated = batch.flags[:, 0].copy()
        truncated = batch.flags[:, 1].copy()
        np.logical_or(terminated, truncated, out=self._autoreset)
        return batch.obs.copy(), batch.reward.copy(), terminated, truncated, self._infos()

    def _infos(self) -> dict[str, Any]:
        batch = self._batch
        infos: dict[str, Any] = batch.metrics()
        infos["state"] = batch.memory[:, 0:10].copy()
        infos["voltage"] = batch.applied.copy()
        infos["sample"] = batch.sample.copy()
        if batch.noisy:
            infos["noise_seed"] = batch.noise_seeds.copy()
        # Gymnasium's vector convention: every key has a mask of the environments that
        # report it; here every environment reports every key.
        for key in list(infos):
            infos["_" + key] = self._mask
        return infos
