"""The example plug-in (examples/plugin): its law, then the kind installed and used as a user
would, from the command line and from Python, like a built-in kind.

The law's tests import the example from the checkout. The slow test installs it with
pip into a temporary directory, not into this environment, and runs the commands in
subprocesses with only that directory added to ``PYTHONPATH``, where
``importlib.metadata`` finds its entry point.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexjoint_mj.kinds import JointLawController

ROOT = pathlib.Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin"
KIND = "pid-aw"
PERIOD_S = 1e-3
LIMIT_V = 40.0
# Per-step loop against twin (see tests/test_twin.py: the same RK4, the same law
# arithmetic, rounding apart) on the set point, where no joint sticks.
SAME_LOOP_RTOL = 1e-9
_TIMEOUT_S = 300  # per command; a hung one fails instead of stalling the suite


@pytest.fixture(scope="module")
def pid():
    """The example's package, imported from the checkout (not installed)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(PLUGIN))
        import flexjoint_pid

        yield flexjoint_pid


def _laws(pid):
    """Both implementations as ``step(row (4,), z1, z2, state (1,)) -> u``."""
    work = np.empty((1, 1))
    ints, floats = np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1))

    def compiled(row, z1, z2, state):
        return pid.pid_law(row, z1, z2, 0.0, LIMIT_V, PERIOD_S, 0, ints, floats, state, work)

    def batched(row, z1, z2, state):
        view = state.reshape(1, 1, 1)
        u = pid.pid_numpy_law(row.reshape(1, 1, 4), np.array([[z1]]), np.array([[z2]]),
                              np.zeros(1), LIMIT_V, PERIOD_S, view)
        return float(u[0, 0])

    return {"compiled": compiled, "numpy": batched}


def test_compiled_law_equals_numpy_law_bit_for_bit(pid):
    """Same operations in the same order: equal to the last bit, outputs and states."""
    space = pid.KIND.search_space()
    rng = np.random.default_rng(11)
    rows = space.decode(rng.uniform(size=(40, space.dims))).reshape(40, 2, 4)
    states = np.zeros((40, 2, 1))
    twin_states = states.copy()
    work = np.empty((1, 1))
    ints, floats = np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1))
    for _ in range(30):  # a run of random errors, saturated and not
        z1, z2 = rng.normal(0.0, 0.5, (40, 2)), rng.normal(0.0, 2.0, (40, 2))
        batched = pid.pid_numpy_law(rows, z1, z2, np.zeros(2), LIMIT_V, PERIOD_S, states)
        compiled = np.array([[pid.pid_law(np.ascontiguousarray(rows[b, j]), z1[b, j], z2[b, j],
                                          0.0, LIMIT_V, PERIOD_S, 0, ints, floats,
                                          twin_states[b, j], work)
                              for j in range(2)] for b in range(40)])
        np.testing.assert_array_equal(compiled, batched)
        np.testing.assert_array_equal(twin_states, states)
    assert np.any(np.abs(batched) == LIMIT_V) and np.any(np.abs(batched) < LIMIT_V)


@pytest.mark.parametrize("which", ["compiled", "numpy"])
def test_integral_of_a_constant_error_is_the_closed_form(pid, which):
    """Unsaturated, I after n periods is ki·e·n·Tc (forward Euler is exact for a constant)."""
    law = _laws(pid)[which]
    kp, ki, kd, kt = 20.0, 30.0, 2.0, 10.0
    row = np.array([kp, ki, kd, kt])
    e, rate_error = 0.05, -0.1  # rad, rad/s
    state = np.zeros(1)
    for n in range(2000):
        u = law(row, e, rate_error, state)
        # u = kp·e + ki·∫e + kd·z2 with ∫e = e·n·Tc, the integral before this period.
        assert u == pytest.approx(kp * e + ki * e * n * PERIOD_S + kd * rate_error, rel=1e-12)
    # Never saturated, so the anti-windup term never acted: I = ki·e·t at t = 2 s.
    assert state[0] == pytest.approx(ki * e * 2000 * PERIOD_S, rel=1e-12)
    assert abs(u) < LIMIT_V


@pytest.mark.parametrize("which", ["compiled", "numpy"])
def test_a_saturated_step_stops_the_integrator_at_the_hand_computed_value(pid, which):
    """Under a constant error that saturates the output, the integral term stops growing.

    With e = 1 rad, kp = 60 V/rad (v = 60 V > 40 V from the first period), ki = 50
    V/(rad·s), kt = 10 1/s and z2 = 0, the update is while saturated

        I_{n+1} = I_n + Tc·(ki·e + kt·(L - kp·e - I_n)),

    a linear recursion with fixed point I* = L - kp·e + ki·e/kt = 40 - 60 + 5 = -15 V and
    factor 1 - kt·Tc = 0.99, so I_n = I*·(1 - 0.99^n). The unsaturated voltage settles at
    v* = L + ki·e/kt = 45 V: still saturated, the fixed point is consistent.
    """
    law = _laws(pid)[which]
    L, e, kp, ki, kt = LIMIT_V, 1.0, 60.0, 50.0, 10.0
    fixed = L - kp * e + ki * e / kt
    assert fixed == -15.0
    state = np.zeros(1)
    history = []
    for n in range(1, 3001):
        assert law(np.array([kp, ki, 0.0, kt]), e, 0.0, state) == L
        assert state[0] == pytest.approx(fixed * (1.0 - (1.0 - kt * PERIOD_S) ** n),
                                         rel=1e-9, abs=1e-12)
        history.append(state[0])
    # It moves monotonically to I* and stops there: never past it, 3 s on within 1e-9 V.
    assert np.all(np.diff(history) <= 0.0) and min(history) >= fixed - 1e-12
    assert history[-1] == pytest.approx(fixed, abs=1e-9)
    # When the error reverses, the output leaves the limit at once: v = kp·(-0.1) + I.
    assert law(np.array([kp, ki, 0.0, kt]), -0.1, 0.0, state) == pytest.approx(-6.0 + fixed,
                                                                                abs=1e-9)
    # Without the anti-windup (kt = 0) the same 3 s wind the integral up to ki·e·t = 150 V,
    # and the reversed error leaves the output stuck at +40 V.
    wound = np.zeros(1)
    for _ in range(3000):
        law(np.array([kp, ki, 0.0, 0.0]), e, 0.0, wound)
    assert wound[0] == pytest.approx(ki * e * 3.0, rel=1e-12)
    assert law(np.array([kp, ki, 0.0, 0.0]), -0.1, 0.0, wound) == L


def test_the_kind_refuses_negative_gains(pid):
    with pytest.raises(ValueError, match=r"joint 2: kt = -1\.0: must be >= 0 \(1/s\)"):
        JointLawController(pid.KIND, [[20.0, 1.0, 2.0, 1.0], [20.0, 1.0, 2.0, -1.0]])
    controller = JointLawController(pid.KIND, [[20.0, 0.0, 2.0, 0.0], [15.0, 5.0, 1.0, 3.0]])
    assert controller.to_dict()["joints"][1] == {"kp": 15.0, "ki": 5.0, "kd": 1.0, "kt": 3.0}
    assert pid.KIND.search_space().ranges() == {
        "kp_range": [0.1, 1000.0], "ki_range": [0.1, 10000.0], "kd_range": [0.01, 100.0],
        "kt_range": [0.001, 1000.0]}


# --- installed, used like a built-in --------------------------------------------------

def _run(args, cwd, env) -> subprocess.CompletedProcess:
    completed = subprocess.run(args, capture_output=True, text=True, timeout=_TIMEOUT_S,
                               cwd=cwd, env=env)
    assert completed.returncode == 0, (
        f"{' '.join(map(str, args))} exited {completed.returncode}\n"
        f"stdout:\n{completed.stdout}\nstderr:\n{completed.stderr}")
    return completed


_RELOAD = """
import json
from flexjoint_mj.kinds import controller_to_dict, load_controller
from flexjoint_mj.scenarios import get_scenario, with_duration
from flexjoint_mj.twin import ControllerBatch, simulate_batch

controller = load_controller("p.json")
batch = ControllerBatch.from_controllers([controller])
scenario = with_duration(get_scenario("setpoint"), 1.0)
compiled = simulate_batch(batch, scenario)
reference = simulate_batch(batch, scenario, backend="numpy")
print(json.dumps({"type": type(controller).__name__, "kind": controller.kind,
                  "vector": controller.to_vector().tolist(), "file": controller_to_dict(controller),
                  "compiled": float(compiled.mrse[0]), "numpy": float(reference.mrse[0]),
                  "backend": compiled.meta["backend"]}))
"""


@pytest.mark.slow
def test_installed_plugin_is_tuned_simulated_and_reloaded_like_a_builtin(tmp_path):
    # pip builds in the source tree (build/, *.egg-info): build a copy, not the checkout.
    source = tmp_path / "source"
    shutil.copytree(PLUGIN, source, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__"))
    site = tmp_path / "site"
    _run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
          "--quiet", "--target", str(site), str(source)], cwd=tmp_path, env=None)
    assert not (site / "flexjoint_mj").exists()  # the package itself is not copied
    work = tmp_path / "work"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))

    listed = _run([sys.executable, "-m", "flexjoint_mj.tune", "--help"], work, env).stdout
    assert "{t1,it2,pd,lqr,pid-aw}" in listed.replace("\n", "").replace(" ", "")

    _run([sys.executable, "-m", "flexjoint_mj.tune", "--controller", KIND, "--scenario",
          "setpoint", "--duration", "1", "--particles", "6", "--iterations", "3",
          "--out", "p.json", "--json", "t.json"], work, env)
    tuned = json.loads((work / "t.json").read_text())
    assert tuned["controller"] == KIND and tuned["iterations"] == 3
    assert tuned["search_space"] == {"kind": KIND, "kp_range": [0.1, 1000.0],
                                     "ki_range": [0.1, 10000.0], "kd_range": [0.01, 100.0],
                                     "kt_range": [0.001, 1000.0]}
    best = tuned["mrse"]  # the best's MRSE on the nominal plant (the cost adds more)
    assert 0.0 < best <= tuned["best_cost"] < 1.0  # rad; the arm moved towards 1 rad
    # The tune's re-check on MujocoPlant (the per-step loop around MuJoCo's mechanics).
    # On this loop, where no joint sticks, it agrees with the twin to rounding (measured
    # 1e-15 relative); asserted is the command's own warning bound, as in test_tune.py.
    assert abs(tuned["mujoco_check"]["relative_gap"]) <= 1e-2

    _run([sys.executable, "-m", "flexjoint_mj.simulate", "--scenario", "setpoint", "--params",
          "p.json", "--duration", "1", "--plant", "analytic", "--json", "s.json"], work, env)
    simulated = json.loads((work / "s.json").read_text())
    assert simulated["controller"] == KIND and simulated["controller_source"] == "p.json"
    # The per-step loop (numpy law, stepper state) against the twin (compiled law).
    assert simulated["mrse"] == pytest.approx(best, rel=SAME_LOOP_RTOL)

    reloaded = json.loads(_run([sys.executable, "-c", _RELOAD], work, env).stdout)
    assert reloaded["type"] == "JointLawController" and reloaded["kind"] == KIND
    assert reloaded["vector"] == tuned["best_vector"]
    assert reloaded["file"] == tuned["parameters"]
    # The same compiled twin on the same controller: the reported MRSE, bit for bit.
    assert reloaded["backend"] == "compiled" and reloaded["compiled"] == best
    assert reloaded["numpy"] == pytest.approx(best, rel=SAME_LOOP_RTOL)
