"""What the observer-based feedback costs in time: the same loops with and without it.

For each shipped tracking controller (T1, IT2, PD) with its gains as shipped, with and
without the default observer, and for the shipped LQR (always on its observer):

* the compiled twin, a batch of ``--runs`` loops through the realistic sensors, all
  threads, on the reduced model and on MuJoCo;
* the LQR kind's gain design for a swarm's 150 weight vectors (one batched doubling solve).

Prints seconds and the ratio with / without. Wall-clock on a shared machine: noisy.
Run: ``python benchmarks/bench_observer.py [--runs 64] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from _timing import timed  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

import flexjoint_mj  # noqa: F401  (GL backend before mujoco)
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.observer import ObserverSettings, lqr_feedback_rows
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.twin import ControllerBatch, simulate_batch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = get_scenario("tracking")
    for plant in ("twin", "mujoco"):
        for kind in ("t1", "it2", "pd"):
            base = shipped_controller(kind, "tracking")
            seconds = []
            for observer in (None, ObserverSettings()):
                controller = dataclasses.replace(base, observer=observer)
                batch = ControllerBatch.from_controllers([controller] * args.runs)

                def run(batch=batch, plant=plant):
                    simulate_batch(batch, scenario, plant=plant, sensors=REALISTIC)

                run()  # compile and warm
                seconds.append(timed(run, args.repeat))
            print(f"{plant:6s} {kind:4s} {args.runs} runs: without {seconds[0]:.3f} s, with the "
                  f"observer {seconds[1]:.3f} s, ratio {seconds[1] / seconds[0]:.2f}")
        lqr = ControllerBatch.from_controllers([shipped_controller("lqr", "tracking")] * args.runs)

        def run_lqr(lqr=lqr, plant=plant):
            simulate_batch(lqr, scenario, plant=plant, sensors=REALISTIC)

        run_lqr()
        lqr_time = timed(run_lqr, args.repeat)
        print(f"{plant:6s} lqr  {args.runs} runs: {lqr_time:.3f} s")
    weights = np.ones((150, 2, 4))
    rng = np.random.default_rng(0)
    weights[:, :, 0:3] = 10 ** rng.uniform([2, -3, 2], [9, 5, 11], (150, 2, 3))
    design = timed(lambda: lqr_feedback_rows(PAPER_PLANT, 1e-3, weights.reshape(-1, 8)),
                   args.repeat)
    print(f"LQR design of 150 weight vectors (one batched doubling solve): {design:.3f} s")


if __name__ == "__main__":
    main()
