"""Speed of the Gymnasium environment against the compiled closed loop alone.

Side by side, in one run, with a trivial policy (zero voltage on both motors):

* the vector environment (``gymnasium.make_vec(..., vectorization_mode=
  "vector_entry_point")``) at N environments on the twin (``plant="analytic"``) and on
  MuJoCo: environment steps per second, and the same work in the compiled closed loop
  of :func:`flexjoint_mj.twin.simulate_batch` (N runs of a PD with zero gains, which
  applies zero voltage, for as many periods): the ratio is the Gymnasium layer's cost;
* the bare kernel of the vector environment (:class:`flexjoint_mj.gym.engine.EnvBatch`
  stepped without the Gymnasium layer) on one thread and on all of numba's: what the
  integration and the sensors cost per environment step, and what the second thread
  adds;
* the single environment on MuJoCo through ``gymnasium.make`` (its wrappers included)
  and unwrapped.

Rates are of wall-clock time, the best of a few runs, and beside them of this process's
CPU time (all its threads), the figure that moves least while other jobs share the
cores: on an idle machine the wall rate of T fully used threads approaches T times the
CPU rate. The machine's load and core count are printed with them. Run:
``python benchmarks/bench_gym.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numba
import numpy as np

import flexjoint_mj.gym as fg
from flexjoint_mj.gym.engine import EnvBatch
from flexjoint_mj.gym.settings import env_settings
from flexjoint_mj.scenarios import get_scenario, with_duration
from flexjoint_mj.twin import ControllerBatch, simulate_batch
from flexjoint_mj.twin.advance import M_EVALUATIONS

TARGETS = {"twin": 1_000_000, "mujoco": 100_000, "single": 10_000, "layer": 1.5}


def timed(function, repeat: int) -> tuple[float, float]:
    """Best wall time of ``repeat`` calls, and the process CPU time of that call, s."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        function()
        elapsed = (time.perf_counter() - wall, time.process_time() - cpu)
        best = min(best, elapsed)
    return best


def vector_rate(plant: str, count: int, steps: int, repeat: int) -> dict[str, float]:
    """Steps per second (wall and CPU) of the vector env and of the compiled loop alone."""
    env = gym.make_vec(fg.GENERIC_ID, num_envs=count, vectorization_mode="vector_entry_point",
                       plant=plant)
    zero = np.zeros((count, 2))
    # Seeded once, outside the timing: a seeded reset makes N generators (0.1 s at N =
    # 4096), which an episode of 10,000 steps pays once. The repeats continue the episode.
    env.reset(seed=0)
    env.step(zero)

    def episode_part():
        for _ in range(steps):
            env.step(zero)

    env_wall, env_cpu = timed(episode_part, repeat)
    scenario = with_duration(get_scenario("tracking"), steps * 1e-3)
    batch = ControllerBatch("pd", np.zeros((count, 4)))
    engine = "twin" if plant == "analytic" else "mujoco"
    simulate_batch(batch, scenario, plant=engine)
    loop_wall, loop_cpu = timed(lambda: simulate_batch(batch, scenario, plant=engine), repeat)
    work = count * steps
    return {"env": work / env_wall, "env_cpu": work / env_cpu, "loop": work / loop_wall,
            "loop_cpu": work / loop_cpu}


def kernel_rates(plant: str, count: int, steps: int, repeat: int) -> dict[int, tuple]:
    """Steps per second (wall, CPU) and evaluations per step of the bare kernel, by threads."""
    settings = env_settings("tracking", plant=plant)
    rates = {}
    for threads in sorted({1, numba.get_num_threads()}):
        batch = EnvBatch(settings, count, parallel=threads > 1, threads=threads)
        batch.run(np.ones(count, dtype=np.bool_))
        stepping = np.zeros(count, dtype=np.bool_)
        batch.run(stepping)

        def run(batch=batch, stepping=stepping):
            for _ in range(steps):
                batch.run(stepping)

        wall, cpu = timed(run, repeat)
        evaluations = batch.memory[:, M_EVALUATIONS].sum() / batch.sample.sum()
        rates[threads] = (count * steps / wall, count * steps / cpu, evaluations)
    return rates


def single_rate(steps: int, repeat: int) -> list[tuple[float, float]]:
    """Steps per second (wall, CPU) of one MuJoCo environment: gymnasium.make, unwrapped."""
    wrapped = gym.make(fg.GENERIC_ID, plant="mujoco")
    rates = []
    for env in (wrapped, wrapped.unwrapped):
        zero = np.zeros(2)

        def run(env=env, zero=zero):
            for _ in range(steps):
                env.step(zero)

        env.reset(seed=0)
        wall, cpu = timed(run, repeat)
        rates.append((steps / wall, steps / cpu))
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    parser.add_argument("--envs", type=int, default=4096, help="N of the twin's vector env")
    parser.add_argument("--mujoco-envs", type=int, default=1024,
                        help="N of MuJoCo's vector env")
    args = parser.parse_args()
    repeat = 2 if args.quick else 3
    steps = 100 if args.quick else 400
    print(f"{os.cpu_count()} cores, numba {numba.__version__} with "
          f"{numba.get_num_threads()} threads, gymnasium {gym.__version__}, "
          f"{platform.python_version()}; load average {os.getloadavg()[0]:.1f} at the start")
    for plant, count, target in (("analytic", args.envs, TARGETS["twin"]),
                                 ("mujoco", args.mujoco_envs, TARGETS["mujoco"])):
        start = time.perf_counter()
        r = vector_rate(plant, count, steps, repeat)
        print(f"vector env, {plant}, N = {count}: {r['env']:,.0f} steps/s wall (target "
              f"{target:,}), {r['env_cpu']:,.0f} per CPU second; compiled loop alone "
              f"{r['loop']:,.0f} wall, {r['loop_cpu']:,.0f} per CPU second; Gymnasium layer "
              f"{r['loop'] / r['env']:.2f}x the loop's wall time, "
              f"{r['loop_cpu'] / r['env_cpu']:.2f}x its CPU time (target <= {TARGETS['layer']}x) "
              f"[{time.perf_counter() - start:.1f} s]")
        for threads, (wall, cpu, evaluations) in kernel_rates(plant, count, steps,
                                                               repeat).items():
            print(f"  bare kernel, {threads} thread{'s' if threads > 1 else ''}: {wall:,.0f} "
                  f"steps/s wall, {cpu:,.0f} per CPU second ({1e9 / cpu:,.0f} ns per step), "
                  f"{evaluations:.2f} model evaluations per step")
    (made, made_cpu), (bare, bare_cpu) = single_rate(1000 if args.quick else 3000, repeat)
    print(f"single env, mujoco: {made:,.0f} steps/s wall through gymnasium.make (target "
          f"{TARGETS['single']:,}), {made_cpu:,.0f} per CPU second; unwrapped {bare:,.0f} "
          f"wall, {bare_cpu:,.0f} per CPU second")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
