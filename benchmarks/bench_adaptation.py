"""What the adaptive feed-forward costs in time: the same loops with and without it.

For each shipped tracking controller (T1, IT2, PD), with its feed-forward as shipped
and with the same gains in the other of ``flatness+start`` and
``flatness+start+adaptive``:

* the compiled twin, a batch of ``--draws`` plants of ±20 % error (the acceptance's
  parameter-error figure), all threads;
* the per-step loop of :func:`flexjoint_mj.closed_loop.run` on MuJoCo, one 10 s run
  (what ``simulate`` runs).

Prints seconds and the ratio adaptive / fixed. Wall-clock on a shared machine: noisy.
Run: ``python benchmarks/bench_adaptation.py [--draws 200] [--repeat 3]``.
"""

from __future__ import annotations

import argparse

from _timing import timed  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

import flexjoint_mj  # noqa: F401  (GL backend before mujoco)
from flexjoint_mj import uncertainty
from flexjoint_mj.closed_loop import run
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.kinds.files import with_feedforward
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import MujocoPlant
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.twin import ControllerBatch, simulate_batch

MODES = ("flatness+start", "flatness+start+adaptive")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = get_scenario("tracking")
    _, drawn = uncertainty.draw_plants(args.draws, 0.2, 2026, PAPER_PLANT,
                                       uncertainty.ALL_BUT_GEOMETRY)
    print(f"tracking, 10 s; twin: {args.draws} drawn plants per batch; per step: one "
          f"MuJoCo run; best of {args.repeat}")
    print(f"{'kind':<6}{'loop':<22}{MODES[0]:>18}{MODES[1]:>26}{'ratio':>8}")
    for kind in ("t1", "it2", "pd"):
        shipped = shipped_controller(kind, "tracking")
        controllers = {mode: with_feedforward(shipped, mode) for mode in MODES}
        twin, step = {}, {}
        for mode, controller in controllers.items():
            batch = ControllerBatch.from_controllers([controller] * args.draws)
            twin[mode] = timed(lambda b=batch: simulate_batch(
                b, scenario, params=list(drawn), feedforward_model=PAPER_PLANT),
                repeat=args.repeat)
            step[mode] = timed(lambda c=controller: run(MujocoPlant(), c, scenario),
                               repeat=args.repeat)
        for name, times in (("twin batch (s)", twin), ("per-step MuJoCo (s)", step)):
            fixed, adaptive = times[MODES[0]], times[MODES[1]]
            print(f"{kind:<6}{name:<22}{fixed:>18.3f}{adaptive:>26.3f}"
                  f"{adaptive / fixed:>8.2f}")


if __name__ == "__main__":
    main()
