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

import sys
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flexjoint_mj.gym import kernels as kn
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


class _Outputs:
    """The arrays that reset and step hand out, filled again once the caller holds none.

    Every step returns arrays of its own: the batch's buffers change at the next step.
    Allocated anew at each step (some 1.3 MB at N = 4096) they made the C allocator
    return the memory to the system at each release and fault it in again, some 260
    page faults and 1.5 ms per step on the loaded development machine, more than the
    rest of the layer. An array whose only reference is this pool's (a view of it
    counts as a reference) cannot be reached by anyone else, so it is refilled instead;
    arrays still held stay untouched and a new set is made.

    Parameters
    ----------
    shapes : dict
        ``name: (shape, dtype)`` of each array of a set.
    """

    KEEP = 3  # sets kept for reuse: a caller that holds one step's arrays, and spares

    def __init__(self, shapes: dict[str, tuple[tuple[int, ...], Any]]) -> None:
        self._shapes = shapes
        self._sets: list[dict[str, np.ndarray]] = []
        # The count of an unheld array, read the same way as in `take` (the interpreter's
        # own temporary references differ between Python versions).
        self._unheld = 0
        self._unheld = max(self._counts(self._new()))

    def _new(self) -> dict[str, np.ndarray]:
        arrays = {name: np.empty(shape, dtype) for name, (shape, dtype) in self._shapes.items()}
        if len(self._sets) < self.KEEP:
            self._sets.append(arrays)
        return arrays

    @staticmethod
    def _counts(arrays: dict[str, np.ndarray]) -> list[int]:
        return [sys.getrefcount(array) for array in arrays.values()]

    def take(self) -> dict[str, np.ndarray]:
        """Return a set of arrays that no one outside the pool references."""
        for arrays in self._sets:
            if max(self._counts(arrays)) <= self._unheld:
                return arrays
        return self._new()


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
        n, batch = self.num_envs, self._batch
        shapes = {"obs": ((n, batch.obs_size), np.float64), "reward": ((n,), np.float64),
                  "terminated": ((n,), np.bool_), "truncated": ((n,), np.bool_),
                  "figures": ((n, kn.N_FIGURES), np.float64), "mrse": ((n,), np.float64),
                  "clipped_periods": ((n,), np.int64), "state": ((n, 10), np.float64),
                  "voltage": ((n, 2), np.float64), "sample": ((n,), np.int64)}
        if batch.noisy:
            shapes["noise_seed"] = ((n,), np.int64)
        self._outputs = _Outputs(shapes)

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
        out = self._outputs.take()
        np.copyto(out["obs"], batch.obs)
        return out["obs"], self._infos(out)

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
        # The kernel reads the resets before the flags below overwrite them.
        batch.run(self._autoreset)
        out = self._outputs.take()
        terminated, truncated = out["terminated"], out["truncated"]
        np.copyto(terminated, batch.flags[:, 0])
        np.copyto(truncated, batch.flags[:, 1])
        np.logical_or(terminated, truncated, out=self._autoreset)
        np.copyto(out["obs"], batch.obs)
        np.copyto(out["reward"], batch.reward)
        return out["obs"], out["reward"], terminated, truncated, self._infos(out)

    def _infos(self, out: dict[str, np.ndarray]) -> dict[str, Any]:
        batch = self._batch
        # The figures copied whole (contiguous) and handed out as views: a copy of each
        # strided column costs several times more.
        figures, sample, mrse = out["figures"], out["sample"], out["mrse"]
        np.copyto(figures, batch.figures)
        np.copyto(sample, batch.sample)
        np.add(sample, 1.0, out=mrse)
        np.divide(figures[:, kn.G_ERROR_SUM], mrse, out=mrse)  # eq. (22) over k + 1 samples
        np.copyto(out["clipped_periods"], figures[:, kn.G_CLIPPED], casting="unsafe")
        infos: dict[str, Any] = {"mrse": mrse,
                                 "total_variation": figures[:, kn.G_TV1:kn.G_TV2 + 1],
                                 "clipped_periods": out["clipped_periods"],
                                 "max_abs_error": figures[:, kn.G_MAX1:kn.G_MAX2 + 1]}
        np.copyto(out["state"], batch.state)
        np.copyto(out["voltage"], batch.applied)
        infos["state"], infos["voltage"], infos["sample"] = out["state"], out["voltage"], sample
        if batch.noisy:
            np.copyto(out["noise_seed"], batch.noise_seeds)
            infos["noise_seed"] = out["noise_seed"]
        # Gymnasium's vector convention: every key has a mask of the environments that
        # report it; here every environment reports every key.
        for key in list(infos):
            infos["_" + key] = self._mask
        return infos
