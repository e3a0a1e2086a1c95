"""Cost of the reference feed-forward of one scenario, from the nominal model.

Times what every run with feed-forward computes once before its loop, for the 10 s
scenarios at 1 kHz, the reference's derivatives included: the flatness voltages
(:func:`flexjoint_mj.feedforward.feedforward_voltages`) and the same with the planned
start from the scenario's initial state
(:func:`flexjoint_mj.start_plan.planned_feedforward_voltages`, where the start can be
planned). Computed afresh on every repeat (the package keeps the last few per
scenario and model; that memo is not what is timed). Target: at most 50 ms for one
10 s scenario. Prints the best of several repeats (CPU time of this process and wall
time), not asserted.

Run: ``python benchmarks/bench_feedforward.py``
"""

from __future__ import annotations

import time

import numpy as np

from flexjoint_mj.feedforward import feedforward_voltages
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.start_plan import planned_feedforward_voltages

TARGET_MS = 50.0
REPEATS = 7


def _flatness(scenario):
    return feedforward_voltages(scenario.reference_derivatives(4), scenario.control_period_s,
                                PAPER_PLANT)


def _planned(scenario):
    return planned_feedforward_voltages(scenario.reference_derivatives(4),
                                        scenario.initial_state(PAPER_PLANT),
                                        scenario.control_period_s, PAPER_PLANT)


def main() -> None:
    print(f"feed-forward of one scenario (paper's plant), best of {REPEATS}; "
          f"target {TARGET_MS:g} ms")
    for mode, compute in (("flatness", _flatness), ("flatness+start", _planned)):
        for name in ("setpoint", "tracking", "sine"):
            scenario = get_scenario(name)
            try:
                voltages = compute(scenario)  # warm
            except ValueError as error:
                print(f"  {mode:<14} {name:<9} not planned: {error}")
                continue
            cpu, wall = [], []
            for _ in range(REPEATS):
                start_cpu, start_wall = time.process_time(), time.perf_counter()
                compute(scenario)
                cpu.append(time.process_time() - start_cpu)
                wall.append(time.perf_counter() - start_wall)
            peak = float(np.max(np.abs(voltages)))
            print(f"  {mode:<14} {name:<9} {scenario.duration_s:g} s: {1e3 * min(cpu):6.2f} ms "
                  f"CPU, {1e3 * min(wall):6.2f} ms wall; {voltages.shape[0]} periods, "
                  f"peak {peak:.1f} V")


if __name__ == "__main__":
    main()
