"""The package's front door: ``import flexjoint_mj as fj`` and the names it gives."""

import importlib
import subprocess
import sys

import pytest

import flexjoint_mj as fj

# The names the front door promises, and where each one lives.
PROMISED = {
    "run": ("flexjoint_mj.simulate", "simulate"),  # the library function of the command
    "simulate_batch": ("flexjoint_mj.twin", "simulate_batch"),
    "get_scenario": ("flexjoint_mj.scenarios", "get_scenario"),
    "load_controller": ("flexjoint_mj.fuzzy.files", "load_controller"),
    "shipped_controller": ("flexjoint_mj.controllers", "shipped_controller"),
    "get_kind": ("flexjoint_mj.kinds.registry", "get_kind"),
    "PlantParams": ("flexjoint_mj.params", "PlantParams"),
    "tune_controller": ("flexjoint_mj.tuning", "tune_controller"),
}


def test_importing_the_package_loads_neither_numba_nor_mujoco():
    # A fresh interpreter: this one has imported both long ago.
    script = ("import sys, flexjoint_mj as fj\n"
              "heavy = [m for m in ('numba', 'mujoco', 'matplotlib') if m in sys.modules]\n"
              "assert not heavy, heavy\n"
              "fj.PlantParams\n"
              "print(sorted(m for m in ('numba', 'mujoco') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"  # the constants need neither


@pytest.mark.parametrize("name", sorted(PROMISED))
def test_each_front_name_is_the_object_of_its_module(name):
    module, attribute = PROMISED[name]
    assert getattr(fj, name) is getattr(importlib.import_module(module), attribute)
    assert name in fj.__all__ and name in dir(fj)


def test_the_front_door_lists_exactly_its_names_and_refuses_others():
    assert sorted(fj.__all__) == sorted([*PROMISED, "__version__"])
    with pytest.raises(AttributeError, match="no attribute 'simulate_one'"):
        fj.simulate_one  # noqa: B018


def test_simulate_on_the_package_is_the_command_module():
    import flexjoint_mj.simulate

    assert fj.simulate is flexjoint_mj.simulate and callable(fj.simulate.main)
    assert fj.run is fj.simulate.simulate


def test_the_readme_example_runs_through_the_front_door():
    scenario = fj.get_scenario("tracking")
    result = fj.run(fj.shipped_controller("pd", "tracking"), scenario, plant="analytic")
    # The shipped tracking PD's accuracy on the analytic plant, ideal sensors: about
    # 1e-3 rad; 5e-3 says the run tracked, whatever the machine's rounding.
    assert result.metrics.mrse < 5e-3
    assert result.trajectory.time_s[-1] == pytest.approx(scenario.duration_s, rel=1e-12)
