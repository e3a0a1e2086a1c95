"""N environments as arrays, stepped by one compiled call (:mod:`flexjoint_mj.gym.kernels`).

:class:`EnvBatch` owns everything an environment keeps between steps (plant memory,
sensor filters, delay line, noise, running figures) as arrays with a leading axis of N,
and the per-environment random generators. The single environment is a batch of one;
the vector environment a batch of N; both run the same kernel, so environment ``i`` of
a vector is, bit for bit, the single environment seeded as it is.

Python runs per environment only at a reset that draws something (a plant with
``plant_error``, a noise seed with noisy sensors) and every 1024 samples to refill a
noisy environment's noise; a plain reset or step is vectorised or compiled.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.extending import typeof_impl

from flexjoint_mj.closed_loop import scenario_feedforward
from flexjoint_mj.gym import kernels as kn
from flexjoint_mj.gym.settings import EnvSettings
from flexjoint_mj.integration import resolve_integrator
from flexjoint_mj.params import PlantParams
from flexjoint_mj.sensors import filter_coefficient
from flexjoint_mj.signals import disturbance_samples
from flexjoint_mj.twin import advance as adv
from flexjoint_mj.twin.plant_kernels import pack_params

__all__ = ["EnvBatch", "NOISE_ROWS"]

NOISE_ROWS = 1024
"""Rows of each noisy environment's noise buffer, refilled from its own generator (the
same numbers as :func:`flexjoint_mj.sensors.noise_samples` draws at once)."""

_SEED_LIMIT = 2**63  # seeds drawn from an environment's generator: [0, 2⁶³)


class _FunctionAddress:
    """A plant advance as the kernel's first-class function argument, typed once.

    Numba types an argument by its ``_numba_type_`` and takes a first-class function's
    address from ``__wrapper_address__``; a dispatcher is typed and looked up anew at
    every call instead, some 0.1 ms, more than a period of one environment takes.
    """

    def __init__(self, dispatcher) -> None:
        from numba.core.types.function_type import CompileResultWAP

        compiled = CompileResultWAP(dispatcher.overloads[adv.ADVANCE_SIGNATURE.args])
        self._numba_type_ = adv.ADVANCE_TYPE
        self._address = compiled.__wrapper_address__()
        self._keep = (dispatcher, compiled)

    def __wrapper_address__(self) -> int:
        return self._address


@typeof_impl.register(_FunctionAddress)
def _typeof_function_address(value, context):
    # Registered, numba types the argument at once; its generic path first tries (and
    # fails) to read the object as a buffer, 9 µs of every call.
    return value._numba_type_


class _MujocoModels:
    """Compiled models of the plants in use, each with one ``mjData`` per worker thread."""

    def __init__(self, rotor_mount: str, threads: int) -> None:
        self.rotor_mount = rotor_mount
        self.threads = threads
        self._entries: dict[PlantParams, tuple] = {}
        self.handles = np.zeros((threads, 0, 0), dtype=np.intp)

    def indices(self, plants) -> np.ndarray:
        """Return each plant's model index, building models for new plants, dropping unused."""
        import mujoco

        from flexjoint_mj.plant import engine

        wanted = dict.fromkeys(plants)
        changed = set(wanted) != set(self._entries)
        for params in wanted:
            if params not in self._entries:
                model = engine.compile_model(params, rotor_mount=self.rotor_mount, scene=False,
                                             arena_bytes=engine.BATCH_ARENA_BYTES)
                data = [mujoco.MjData(model) for _ in range(self.threads)]
                self._entries[params] = (model, data, [engine.handle_row(model, d) for d in data])
        for params in [p for p in self._entries if p not in wanted]:
            del self._entries[params]
        order = {params: m for m, params in enumerate(self._entries)}
        if changed or self.handles.shape[1] != len(order):
            from flexjoint_mj.plant import stage_kernels

            handles = np.zeros((self.threads, len(order), stage_kernels.N_HANDLE), dtype=np.intp)
            for params, m in order.items():
                for t in range(self.threads):
                    handles[t, m] = self._entries[params][2][t]
            self.handles = handles
        return np.array([order[p] for p in plants], dtype=np.int64)

    @property
    def nv(self) -> int:
        model = next(iter(self._entries.values()))[0]
        return int(model.nv)


class EnvBatch:
    """The state of N environments of one :class:`~flexjoint_mj.gym.settings.EnvSettings`.

    Parameters
    ----------
    settings : EnvSettings
        The environments' settings.
    count : int
        N, the number of environments.
    parallel : bool
        Step them on numba's threads (the vector environment) or in the caller's.
    threads : int, optional
        With ``parallel``: how many of numba's threads (default all).
    """

    def __init__(self, settings: EnvSettings, count: int, *, parallel: bool,
                 threads: int | None = None) -> None:
        self.settings = settings
        self.count = n = int(count)
        scenario = settings.scenario
        self.period_s = scenario.control_period_s
        self.steps = scenario.n_steps
        samples = self.steps + 1
        self.nominal = settings.plant_params
        time_s, q_ref, dq_ref = scenario.sampled_reference()
        _, _, ddq_ref = scenario.reference(time_s)
        self.time_s = time_s
        self.reference = np.ascontiguousarray(
            np.concatenate([q_ref, dq_ref, np.asarray(ddq_ref, dtype=float)], axis=1))
        disturbance = disturbance_samples(settings.disturbance, time_s)
        self.disturbance = np.zeros((samples, 2)) if disturbance is None else \
            np.ascontiguousarray(disturbance)
        # A copy: the feed-forward's memo hands out read-only arrays.
        # The observation's feed-forward believes in the model it is given, not the plant.
        self.feedforward = (np.array(scenario_feedforward(settings.feedforward, scenario,
                                                          settings.model_params), order="C")
                            if settings.feedforward else np.zeros((samples, 2)))
        self.obs_size = kn.OBSERVATION_SIZE + (2 if settings.feedforward else 0)
        sensors = settings.sensors
        self.noisy = sensors.noisy
        self.noise_rows = min(NOISE_ROWS, samples) if self.noisy else 0
        self.noise = np.zeros((n, self.noise_rows, 4))
        self.noise_start = np.zeros(n, dtype=np.int64)
        self._noise_gens: list = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.drawing = settings.plant_error > 0.0
        self.noise_seeds = np.full(n, -1, dtype=np.int64)

        self.integrator = resolve_integrator(settings.integrator, [self.nominal.coulomb_eps])
        self.parallel = bool(parallel)
        self.threads = numba.config.NUMBA_NUM_THREADS if parallel else 1
        self.run_threads = numba.config.NUMBA_NUM_THREADS if threads is None else int(threads)
        self.kernel = kn.step_kernel(parallel)
        self.plants: list[PlantParams] = [self.nominal] * n
        self.plant_rows = np.ascontiguousarray(np.tile(pack_params(self.nominal), (n, 1)))
        self.x0 = np.ascontiguousarray(np.tile(scenario.initial_state(self.nominal), (n, 1)))
        self._setup_plant()

        self.memory = np.zeros((n, adv.N_MEMORY))
        self.sample = np.zeros(n, dtype=np.int64)
        self.filters = np.zeros((n, kn.N_FILTER))
        self.line = np.zeros((n, settings.delay_steps + 1, 6))
        self.figures = np.zeros((n, kn.N_FIGURES))
        self.obs = np.zeros((n, self.obs_size))
        self.reward = np.zeros(n)
        self.flags = np.zeros((n, 2), dtype=np.bool_)
        self.applied = np.zeros((n, 2))
        self.state = np.zeros((n, 10))
        self.action = np.zeros((n, 2))
        self.no_reset = np.zeros(n, dtype=np.bool_)
        self.ints = self._ints()
        self.floats = self._floats()

    # -- set-up ----------------------------------------------------------------------

    def _setup_plant(self) -> None:
        from flexjoint_mj.twin import plant_kernels

        name = {"ark": "ark_advance", "rk4": "rk4_advance"}[self.integrator]
        if self.settings.engine == "twin":
            advance = getattr(plant_kernels, name)
            self.mujoco = None
            self.handles = np.zeros((self.threads, 1, 0), dtype=np.intp)
            self.models = np.zeros(self.count, dtype=np.int64)
            self.work_shape = np.array([1, 1], dtype=np.int64)
        else:
            from flexjoint_mj.plant import stage_kernels

            advance = getattr(stage_kernels, name)
            self.mujoco = _MujocoModels(self.settings.rotor_mount, self.threads)
            self.models = self.mujoco.indices(self.plants)
            self.handles = self.mujoco.handles
            self.work_shape = np.array(stage_kernels.work_shape(self.mujoco.nv), dtype=np.int64)
        advance.compile(adv.ADVANCE_SIGNATURE)
        self.advance = _FunctionAddress(advance)

    def _ints(self) -> np.ndarray:
        settings, sensors = self.settings, self.settings.sensors
        ints = np.zeros(kn.N_INT_SETTINGS, dtype=np.int64)
        ints[kn.I_DELAY] = settings.delay_steps
        ints[kn.I_STEPS] = self.steps
        ints[kn.I_SENSORS] = int(not sensors.ideal)
        ints[kn.I_LINK_COUNTS] = int(sensors.link_counts_per_rev is not None)
        ints[kn.I_MOTOR_COUNTS] = int(sensors.motor_counts_per_rev is not None)
        ints[kn.I_SPEED_FILTER] = int(sensors.speed_cutoff_hz is not None)
        ints[kn.I_FEEDFORWARD] = int(bool(settings.feedforward))
        ints[kn.I_NOISE_ROWS] = self.noise_rows
        return ints

    def _floats(self) -> np.ndarray:
        settings, sensors = self.settings, self.settings.sensors
        floats = np.zeros(kn.N_FLOAT_SETTINGS)
        floats[adv.S_PERIOD] = self.period_s
        floats[adv.S_STEP] = 5e-4  # s: the plants' RK4 step (integrator="rk4")
        # Δ and α as flexjoint_mj.sensors computes them.
        if sensors.link_counts_per_rev is not None:
            floats[kn.F_LINK_STEP] = 2.0 * math.pi / sensors.link_counts_per_rev
        if sensors.motor_counts_per_rev is not None:
            floats[kn.F_MOTOR_STEP] = 2.0 * math.pi / sensors.motor_counts_per_rev
        if sensors.speed_cutoff_hz is not None:
            floats[kn.F_ALPHA] = filter_coefficient(sensors.speed_cutoff_hz, self.period_s)
        limits, reward = settings.limits, settings.reward
        floats[kn.F_BOUND] = limits.norm
        floats[kn.F_ANGLE_LIMIT] = limits.angle_rad
        floats[kn.F_SPEED_LIMIT] = limits.speed_rad_s
        floats[kn.F_CURRENT_LIMIT] = limits.current_a
        floats[kn.F_W_ERROR] = reward.error_per_rad2
        floats[kn.F_W_EFFORT] = reward.effort_per_v2
        floats[kn.F_W_VARIATION] = reward.variation_per_v2
        return floats

    # -- resets and steps ------------------------------------------------------------

    def seed(self, index: int, seed: int | None) -> np.random.Generator:
        """Give environment ``index`` a fresh generator from ``seed`` (None: from entropy)."""
        rng = np.random.default_rng(seed)
        self.rngs[index] = rng
        return rng

    def _draw(self, indices) -> None:
        """Draw the plant and noise of each reset environment from its own generator."""
        from flexjoint_mj.uncertainty import draw_plants

        settings = self.settings
        changed = False
        for i in indices:
            rng = self.rngs[i]
            if rng is None:
                rng = self.seed(i, None)
            if self.drawing:
                seed = int(rng.integers(_SEED_LIMIT))
                plant = draw_plants(1, settings.plant_error, seed, self.nominal,
                                    settings.plant_error_fields)[1][0]
                self.plants[i] = plant
                self.plant_rows[i] = pack_params(plant)
                self.x0[i] = settings.scenario.initial_state(plant)
                changed = True
            if self.noisy:
                seed = int(rng.integers(_SEED_LIMIT))
                self.noise_seeds[i] = seed
                self._noise_gens[i] = np.random.default_rng(seed)
                self.noise_start[i] = 0
                self._fill_noise(i)
        if changed and self.mujoco is not None:
            self.models = self.mujoco.indices(self.plants)
            self.handles = self.mujoco.handles

    def _fill_noise(self, i: int) -> None:
        sensors = self.settings.sensors
        draws = self._noise_gens[i].standard_normal((self.noise_rows, 4))
        self.noise[i, :, 0:2] = sensors.link_noise_rad * draws[:, 0:2]
        self.noise[i, :, 2:4] = sensors.motor_noise_rad * draws[:, 2:4]

    def _refill(self, reset: np.ndarray) -> None:
        # An environment about to read the sample past its buffer gets the next rows (one
        # being reset has just had its first rows drawn).
        ahead = (self.sample + 1 >= self.noise_start + self.noise_rows) & ~reset
        for i in np.flatnonzero(ahead):
            self.noise_start[i] += self.noise_rows
            self._fill_noise(int(i))

    def run(self, reset: np.ndarray) -> None:
        """Reset the environments where ``reset``, step the others by :attr:`action`."""
        if self.drawing or self.noisy:
            indices = np.flatnonzero(reset)
            if indices.size:
                self._draw(indices)
        if self.noisy:
            self._refill(reset)
        # Blocks are handed to the threads one at a time, not half to each: a thread that
        # the machine's other work delays then takes fewer of them.
        if not self.parallel:
            self._call(reset)
            return
        previous = numba.set_parallel_chunksize(1)
        previous_threads = numba.get_num_threads()
        numba.set_num_threads(self.run_threads)
        try:
            self._call(reset)
        finally:
            numba.set_num_threads(previous_threads)
            numba.set_parallel_chunksize(previous)

    def _call(self, reset: np.ndarray) -> None:
        self.kernel(self.advance, self.memory, self.x0, self.plant_rows, self.handles,
                    self.models, self.work_shape, self.sample, reset, self.action, self.disturbance,
                    self.reference, self.feedforward, self.noise, self.noise_start, self.filters,
                    self.line, self.figures, self.ints, self.floats, self.obs, self.reward,
                    self.flags, self.applied, self.state)
