"""Train a linear feedback on top of the observation's feed-forward by the cross-entropy method.

The policy is ``u = u_ff + K [e1, e2, ė1, ė2]`` (``e = q_ref - q`` measured, ``ė`` its rate,
``u_ff`` the nominal flatness feed-forward the observation carries), eight gains in ``K``.
The cross-entropy method (CEM) samples gain matrices around a mean, runs each on a few
plant draws in one compiled vector environment, and refits the mean and spread to the
best fifth; the score is the episode's return (the environment's reward). Nothing but
numpy and the package: no learning library.

The trained gains are then compared with the shipped T1, IT2 and PD tracking controllers
(each run through the same environment by :func:`flexjoint_mj.gym.as_policy`) on the same
held-out plant draws: MRSE (eq. 22, rad) and the total variation of the voltages (V),
the median over the draws, printed as a table.

Run: ``python examples/gym/train_linear_policy.py [--generations N] [--quick]``; a
few minutes on two cores (``--quick``: under one).
"""

from __future__ import annotations

import argparse
import functools
import time

import gymnasium as gym
import numpy as np

import flexjoint_mj.gym as fg
from flexjoint_mj.controllers import shipped_controller

ENV_OPTIONS = dict(scenario="tracking", plant="analytic", sensors="realistic", plant_error=0.1,
                   feedforward=True)
"""The environment trained and compared on: the tracking run on the twin, through the
realistic encoders, each episode on a plant drawn within ±10 %."""

HELD_OUT_SEEDS = tuple(range(10_000, 10_008))  # draws never used in training
# A PD-like start (V/rad and V·s/rad, the scale of the shipped PD's gains).
START_MEAN = np.array([[50.0, 0.0, 2.0, 0.0], [0.0, 50.0, 0.0, 1.0]])
START_SPREAD = np.array([[30.0, 10.0, 2.0, 1.0], [10.0, 30.0, 1.0, 2.0]])


def features(obs: np.ndarray) -> np.ndarray:
    """``[e1, e2, ė1, ė2]`` of observations ``(..., D)``: reference less measurement."""
    return np.concatenate([obs[..., 7:9] - obs[..., 1:3], obs[..., 9:11] - obs[..., 5:7]],
                          axis=-1)


def run_gains(env, gains: np.ndarray, seeds) -> dict[str, np.ndarray]:
    """Run gain matrices ``(N, 2, 4)`` for one episode of the vector env; their figures.

    An environment that diverged (``terminated``) scores ``-inf``: its shorter episode
    would otherwise collect fewer (negative) rewards than one that tracks to the end.
    """
    count = len(seeds)
    obs, _ = env.reset(seed=list(seeds))
    limit = env.single_action_space.high
    returns = np.zeros(count)
    finished = np.zeros(count, dtype=bool)
    mrse, variation = np.zeros(count), np.zeros(count)
    while not finished.all():
        action = obs[:, 13:15] + np.einsum("nij,nj->ni", gains, features(obs))
        obs, reward, terminated, truncated, info = env.step(np.clip(action, -limit, limit))
        running = ~finished
        returns[running] += reward[running]
        ended = running & (terminated | truncated)
        returns[ended & terminated] = -np.inf
        mrse[ended] = info["mrse"][ended]
        variation[ended] = info["total_variation"][ended].sum(axis=1)
        finished |= ended  # the next step autoresets these; their figures are kept
    return {"return": returns, "mrse": mrse, "total_variation": variation}


def train(generations: int, population: int, draws: int, seed: int, log=print) -> np.ndarray:
    """Return the CEM's mean gains ``(2, 4)`` after ``generations``."""
    rng = np.random.default_rng(seed)
    env = gym.make_vec(fg.GENERIC_ID, num_envs=population * draws,
                       vectorization_mode="vector_entry_point", **ENV_OPTIONS)
    mean, spread = START_MEAN.copy(), START_SPREAD.copy()
    elite = max(2, population // 5)
    for generation in range(generations):
        start = time.perf_counter()
        candidates = mean + spread * rng.standard_normal((population, 2, 4))
        candidates[0] = mean  # the current mean is always scored too
        # Every candidate sees the same draws in a generation, new draws each generation.
        seeds = [int(s) for s in rng.integers(0, 10_000, draws)] * population
        figures = run_gains(env, np.repeat(candidates, draws, axis=0), seeds)
        score = figures["return"].reshape(population, draws).mean(axis=1)
        best = candidates[np.argsort(score)[::-1][:elite]]
        mean, spread = best.mean(axis=0), best.std(axis=0) + 0.02 * np.abs(best.mean(axis=0))
        mrse = figures["mrse"].reshape(population, draws).mean(axis=1)
        log(f"generation {generation + 1}: best return {score.max():.4g}, its MRSE "
            f"{mrse[np.argmax(score)]:.3e} rad ({time.perf_counter() - start:.1f} s)")
    env.close()
    return mean


def compare(gains: np.ndarray, log=print) -> dict[str, tuple[float, float]]:
    """Median MRSE and total variation over the held-out draws: the gains and T1, IT2, PD."""
    count = len(HELD_OUT_SEEDS)
    env = gym.make_vec(fg.GENERIC_ID, num_envs=count, vectorization_mode="vector_entry_point",
                       **ENV_OPTIONS)
    mine = run_gains(env, np.repeat(gains[None], count, axis=0), HELD_OUT_SEEDS)
    rows = {"linear (CEM)": (float(np.median(mine["mrse"])),
                             float(np.median(mine["total_variation"])))}
    single = gym.make(fg.GENERIC_ID, **ENV_OPTIONS)
    for kind in ("t1", "it2", "pd"):
        policy = fg.as_policy(shipped_controller(kind, "tracking"), single)
        mrse, variation = [], []
        for seed in HELD_OUT_SEEDS:  # the single env seeded so is the vector env's draw
            obs, info = single.reset(seed=seed)
            done = False
            while not done:
                obs, _, terminated, truncated, info = single.step(policy(obs))
                done = terminated or truncated
            mrse.append(info["mrse"])
            variation.append(info["total_variation"].sum())
        rows[kind] = (float(np.median(mrse)), float(np.median(variation)))
    log(f"\nheld-out draws: {count}, {ENV_OPTIONS}")
    log(f"{'controller':<14}{'MRSE (rad)':>14}{'total variation (V)':>22}")
    for name, (mrse, variation) in rows.items():
        log(f"{name:<14}{mrse:>14.3e}{variation:>22.1f}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=15)
    parser.add_argument("--population", type=int, default=48)
    parser.add_argument("--draws", type=int, default=4, help="plant draws per candidate")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="4 generations of 24")
    args = parser.parse_args()
    if args.quick:
        args.generations, args.population = 4, 24
    log = functools.partial(print, flush=True)
    start = time.perf_counter()
    gains = train(args.generations, args.population, args.draws, args.seed, log=log)
    log(f"trained in {time.perf_counter() - start:.0f} s; gains K (V/rad, V·s/rad):\n{gains}")
    compare(gains, log=log)


if __name__ == "__main__":
    main()
