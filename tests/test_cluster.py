"""Runs on a Dask cluster give exactly the in-process numbers, survive a lost worker, and
stop in one line, checkpoint kept, when the scheduler goes; missing Dask and a wrong
address are refused in one line before any work."""

import contextlib
import json
import math
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from flexjoint_mj import cluster as cluster_module  # noqa: E402
from flexjoint_mj.cluster import DaskExecutor, InProcess, row_chunks  # noqa: E402
from flexjoint_mj.objectives import deployable_objective  # noqa: E402
from flexjoint_mj.reproduce import experiments  # noqa: E402
from flexjoint_mj.reproduce.settings import TuningSettings  # noqa: E402
from flexjoint_mj.reproduce.tuning import shipped_tunings, tune_all  # noqa: E402
from flexjoint_mj.scenarios import get_scenario, with_duration  # noqa: E402
from flexjoint_mj.search_space import search_space  # noqa: E402
from flexjoint_mj.signals import Disturbance  # noqa: E402
from flexjoint_mj.tune import main as tune_main  # noqa: E402
from flexjoint_mj.tuning import make_objective, tune_controller  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Small but every feature of the cost: two scenarios (their mean), a delay, a
# disturbance, the nudge and two plant draws (seven plants per particle), caps.
SCENARIOS = (with_duration(get_scenario("setpoint"), 0.5), with_duration(get_scenario("sine"), 0.5))
GOAL = deployable_objective(draws=2)
TUNE = ["--controller", "t1", "--duration", "0.5", "--particles", "5", "--iterations", "3",
        "--plants", "2", "--seed", "3"]
# What may differ between two runs of one command: clocks and where it ran.
UNEQUAL = ("wall_seconds", "date")


@pytest.fixture(scope="module")
def client():
    """Three single-threaded worker processes (more than the cores: order must not matter)."""
    cluster = distributed.LocalCluster(n_workers=3, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=50)
    with cluster, distributed.Client(cluster) as connected:
        yield connected


@pytest.fixture
def executor(client):
    client.wait_for_workers(3, timeout=30)  # a test before may have killed one
    return DaskExecutor(client)


def _points(count: int, kind: str = "t1") -> np.ndarray:
    return np.random.default_rng(11).uniform(size=(count, search_space(kind).lower.size))


def test_row_chunks_cover_the_rows_in_order_with_sizes_one_apart():
    for rows, chunks in ((7, 3), (7, 7), (3, 8), (150, 4), (0, 2)):
        parts = row_chunks(rows, chunks)
        assert np.array_equal(np.concatenate([np.arange(rows)[p] for p in parts]),
                              np.arange(rows))
        sizes = [p.stop - p.start for p in parts]
        assert len(parts) == max(1, min(rows, chunks)) and max(sizes) - min(sizes) <= 1


def _costs(executor, points_list):
    space = search_space("t1")
    cost = make_objective(space, SCENARIOS, objective=GOAL, disturbance=Disturbance(2.0),
                          delay_s=0.02, feedforward="flatness", bounded=True,
                          executor=executor)
    # The second call is capped by the first's costs: caps travel with their rows.
    return [cost(points) for points in points_list]


def test_any_chunking_anywhere_gives_the_same_costs_bit_for_bit(executor, monkeypatch):
    points = [_points(7), _points(7)[::-1].copy()]
    reference = _costs(None, points)
    assert np.all(np.isfinite(reference[0]))
    variants = {f"in-process, {n} chunks": InProcess(chunks=n) for n in (2, 3, 5)}
    # As on 1, 2 or 3 workers (one or two chunks each): 7 rows make uneven chunks.
    for chunks in (1, 2, 3, 6):
        dask = DaskExecutor(executor.client)
        monkeypatch.setattr(dask, "chunk_count", lambda rows, n=chunks: min(n, rows))
        variants[f"dask, {chunks} chunks"] = dask
    for label, variant in variants.items():
        for got, want in zip(_costs(variant, points), reference, strict=True):
            assert np.array_equal(got, want), label


def test_a_swarm_on_the_cluster_moves_exactly_as_in_process(executor):
    settings = dict(particles=7, iterations=3, seed=5, objective=GOAL, feedforward="flatness")
    here = tune_controller("it2", SCENARIOS[0], **settings)
    there = tune_controller("it2", SCENARIOS[0], executor=executor, **settings)
    assert np.array_equal(here.point, there.point)
    assert np.array_equal(here.pso.history, there.pso.history)


def test_a_swarm_started_in_process_resumes_on_the_cluster_to_the_same_end(executor, tmp_path):
    settings = dict(particles=5, seed=6, objective=GOAL, feedforward="flatness")
    whole = tune_controller("t1", SCENARIOS[0], iterations=4, **settings)
    checkpoint = tmp_path / "swarm.npz"
    tune_controller("t1", SCENARIOS[0], iterations=2, checkpoint=checkpoint, **settings)
    resumed = tune_controller("t1", SCENARIOS[0], iterations=4, checkpoint=checkpoint,
                              executor=executor, **settings)
    assert np.array_equal(whole.point, resumed.point)
    assert np.array_equal(whole.pso.history, resumed.pso.history)


class _KillOnFirstChunk(distributed.WorkerPlugin):
    """Ends its worker's process the first time, cluster-wide, a chunk starts on one."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def transition(self, key, start, finish, **kwargs):
        if finish == "executing" and "evaluate_rows" in str(key):
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                return
            os._exit(1)


def test_a_worker_lost_mid_iteration_changes_nothing(executor, tmp_path):
    settings = dict(particles=6, iterations=3, seed=8, objective=GOAL, feedforward="flatness")
    here = tune_controller("t1", SCENARIOS[0], **settings)
    marker = tmp_path / "killed"
    executor.client.register_plugin(_KillOnFirstChunk(str(marker)), name="kill-once")
    try:
        there = tune_controller("t1", SCENARIOS[0], executor=executor, **settings)
    finally:
        executor.client.unregister_worker_plugin("kill-once")
    assert marker.exists(), "the plugin did kill a worker"
    assert np.array_equal(here.point, there.point)
    assert np.array_equal(here.pso.history, there.pso.history)


def test_a_shared_value_outlives_every_worker_that_held_it(executor):
    handle = executor.share(np.arange(4.0))
    distributed.wait(handle)
    holders = executor.client.who_has(handle)[handle.key]
    assert holders
    for address in holders:
        with contextlib.suppress(Exception):
            executor.client.run(os._exit, 1, workers=[address], on_error="ignore")
    # Scattered data would now be gone for good; the held value is rebuilt.
    got = executor.map(np.add, [1.0, 2.0], shared=handle)
    assert [list(value) for value in got] == [[1.0, 2.0, 3.0, 4.0], [2.0, 3.0, 4.0, 5.0]]


def _same(here, there):
    """Equal JSON trees, bit for bit (json keeps floats' repr), clocks aside."""
    if isinstance(here, dict):
        assert set(here) == set(there)
        for key in here:
            if key not in UNEQUAL and key != "seconds":
                _same(here[key], there[key])
    elif isinstance(here, list):
        assert len(here) == len(there)
        for a, b in zip(here, there, strict=True):
            _same(a, b)
    else:
        assert here == there


def test_tune_with_a_local_cluster_writes_what_in_process_writes(tmp_path, capsys):
    reports = {}
    for name, extra in (("here", []), ("local", ["--scheduler", "local"])):
        reports[name] = tmp_path / f"{name}.json"
        assert tune_main([*TUNE, "--json", str(reports[name]), *extra]) == 0
    capsys.readouterr()
    here, local = (json.loads(reports[n].read_text()) for n in ("here", "local"))
    assert (here["settings"].pop("scheduler"), local["settings"].pop("scheduler")) == \
        (None, "local")
    _same(here, local)


def _json_mrse(values) -> list:
    return [None if not math.isfinite(v) else v for v in np.ravel(values)]


def test_the_studys_farmed_batches_and_tunings_match_in_process(executor, tmp_path):
    tunings = shipped_tunings()
    here = {"table5": experiments.table5(tunings, (0.0, 4.0)),
            "sim5": experiments.delay_runs(tunings, (0.2,), keep={"t1": 0}),
            "mc": experiments.monte_carlo(tunings, 5, 0.2, 1),
            "grid": experiments.disturbance_delay_grid(tunings, (0.0, 4.0), (0.0, 0.1))}
    there = {"table5": experiments.table5(tunings, (0.0, 4.0), executor=executor),
             "sim5": experiments.delay_runs(tunings, (0.2,), keep={"t1": 0},
                                            executor=executor),
             "mc": experiments.monte_carlo(tunings, 5, 0.2, 1, executor=executor),
             "grid": experiments.disturbance_delay_grid(tunings, (0.0, 4.0), (0.0, 0.1),
                                                        executor=executor)}
    for name in tunings:
        assert np.array_equal(here["table5"][name], there["table5"][name])
        assert np.array_equal(here["grid"][name], there["grid"][name])
        assert np.array_equal(here["mc"].mrse[name], there["mc"].mrse[name])
        assert np.array_equal(here["mc"].nominal[name], there["mc"].nominal[name])
        assert np.array_equal(here["sim5"][0.2][name].mrse, there["sim5"][0.2][name].mrse)
    kept = (here["sim5"][0.2]["t1"].trajectories[0], there["sim5"][0.2]["t1"].trajectories[0])
    assert np.array_equal(kept[0].state, kept[1].state)
    # The tunings (kind x seed): each swarm's iterations farmed out, the same tunings.
    tiny = TuningSettings(seeds=1, particles=3, iterations=2)
    alone = tune_all(tiny, tmp_path / "here")
    farmed = tune_all(tiny, tmp_path / "there", executor=executor)
    for name, items in alone.items():
        assert [t.cost for t in items] == [t.cost for t in farmed[name]]
        assert np.array_equal(items[0].history, farmed[name][0].history)
        assert np.array_equal(items[0].controller.to_vector(),
                              farmed[name][0].controller.to_vector())


@pytest.mark.slow
def test_reproduce_quick_on_a_cluster_writes_the_in_process_numbers(client, tmp_path, capsys):
    from flexjoint_mj.reproduce.cli import main as reproduce_main

    client.wait_for_workers(3, timeout=30)
    out = tmp_path / "report"
    assert reproduce_main(["--quick", "--out", str(out), "--scheduler",
                           client.scheduler.address]) == 0
    capsys.readouterr()
    results = json.loads((out / "results.json").read_text())
    tunings = shipped_tunings()
    robustness = results["robustness"]
    amplitudes = tuple(results["table5"]["amplitudes_v"])
    table5 = experiments.table5(tunings, amplitudes)
    mc = robustness["monte_carlo"]
    sample = experiments.monte_carlo(tunings, mc["draws"], mc["spread"], mc["seed"])
    grid = experiments.disturbance_delay_grid(tunings, robustness["grid"]["amplitudes_v"],
                                              robustness["grid"]["delays_s"])
    for name in tunings:
        assert _json_mrse(results["table5"][name]["mrse"]) == _json_mrse(table5[name])
        assert _json_mrse(mc["mrse"][name]) == _json_mrse(sample.mrse[name])
        assert _json_mrse(robustness["grid"]["mrse"][name]) == _json_mrse(grid[name])


# -- failures -----------------------------------------------------------------------------


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("command", ["tune", "reproduce"])
def test_without_dask_the_flag_says_what_to_install(command, monkeypatch, capsys, tmp_path):
    from flexjoint_mj.reproduce.cli import main as reproduce_main

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    if command == "tune":
        status = tune_main([*TUNE, "--json", str(tmp_path / "r.json"), "--scheduler", "local"])
    else:
        status = reproduce_main(["--quick", "--out", str(tmp_path / "o"), "--scheduler",
                                 "local"])
    line = _one_line(capsys.readouterr().err)
    assert status == 2 and 'pip install -e ".[cluster]"' in line
    assert list(tmp_path.iterdir()) == []


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_address_with_no_scheduler_is_refused_quickly(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.perf_counter()
    status = tune_main([*TUNE, "--json", str(tmp_path / "r.json"), "--scheduler", address])
    elapsed = time.perf_counter() - start
    line = _one_line(capsys.readouterr().err)
    assert status == 2 and address in line and "no Dask scheduler answered" in line
    # The connect timeout, plus start-up slack on a loaded machine.
    assert elapsed < cluster_module.CONNECT_TIMEOUT_S + 10.0
    assert list(tmp_path.iterdir()) == []


def _environment() -> dict:
    # The scheduler and workers import this checkout, one numba thread each.
    return dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1")


def _wait_for_a_worker(address: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:  # the scheduler itself may not listen yet
        try:
            with distributed.Client(address, timeout=5) as client:
                client.wait_for_workers(1, timeout=max(deadline - time.monotonic(), 1.0))
                return
        except OSError:
            assert time.monotonic() < deadline, "the scheduler or its worker never came up"
            time.sleep(0.2)


def _iterations(checkpoint: pathlib.Path) -> int:
    try:
        with np.load(checkpoint) as archive:
            return int(json.loads(str(archive["header"]))["iteration"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.slow
def test_a_lost_scheduler_stops_in_one_line_and_the_checkpoint_resumes(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    dask = pathlib.Path(sys.executable).with_name("dask")
    env = _environment()
    checkpoint = tmp_path / "swarm.npz"
    command = ["--controller", "t1", "--duration", "0.5", "--particles", "4",
               "--iterations", "300", "--plants", "1", "--seed", "2"]
    processes = []
    try:
        scheduler = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                                      address.rsplit(":", 1)[1], "--no-dashboard"], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        processes.append(scheduler)
        processes.append(subprocess.Popen([str(dask), "worker", address, "--nthreads", "1",
                                           "--no-dashboard"], env=env,
                                          stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        # The command gives a scheduler CONNECT_TIMEOUT_S for its first worker (a refusal
        # tested elsewhere); a loaded machine can take longer than that to start one, so
        # the command starts once the worker has joined.
        _wait_for_a_worker(address, timeout_s=120)
        tune = subprocess.Popen([sys.executable, "-m", "flexjoint_mj.tune", *command,
                                 "--checkpoint", str(checkpoint), "--json",
                                 str(tmp_path / "lost.json"), "--scheduler", address],
                                env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        processes.append(tune)
        deadline = time.monotonic() + 120
        while _iterations(checkpoint) < 3 and tune.poll() is None:
            assert time.monotonic() < deadline, "the tuning never got going"
            time.sleep(0.05)
        scheduler.kill()
        _, err = tune.communicate(timeout=60)
    finally:
        for process in processes:
            with contextlib.suppress(OSError):
                process.kill()
            process.wait(timeout=30)
    line = _one_line(err)
    assert tune.returncode == 2 and "lost the Dask scheduler" in line and str(checkpoint) in line
    assert not (tmp_path / "lost.json").exists(), "a failed command leaves no outputs"
    assert 3 <= _iterations(checkpoint) < 300
    # The same command, in-process now, resumes and ends where an uninterrupted run ends.
    assert tune_main([*command, "--checkpoint", str(checkpoint),
                      "--json", str(tmp_path / "resumed.json")]) == 0
    assert tune_main([*command, "--json", str(tmp_path / "whole.json")]) == 0
    capsys.readouterr()
    resumed, whole = (json.loads((tmp_path / f"{n}.json").read_text())
                      for n in ("resumed", "whole"))
    assert resumed["resumed"] and resumed["history"] == whole["history"]
    assert resumed["best_vector"] == whole["best_vector"]


@pytest.mark.slow
def test_ctrl_c_at_the_terminal_spares_the_local_workers_and_keeps_the_checkpoint(tmp_path):
    # A terminal's Ctrl-C goes to the whole process group, local workers included.
    checkpoint = tmp_path / "swarm.npz"
    tune = subprocess.Popen([sys.executable, "-m", "flexjoint_mj.tune", "--controller", "t1",
                             "--duration", "0.5", "--particles", "4", "--iterations", "400",
                             "--plants", "1", "--checkpoint", str(checkpoint), "--scheduler",
                             "local"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _iterations(checkpoint) < 2 and tune.poll() is None:
            assert time.monotonic() < deadline, "the tuning never got going"
            time.sleep(0.05)
        os.killpg(tune.pid, signal.SIGINT)
        _, err = tune.communicate(timeout=60)
    finally:
        with contextlib.suppress(OSError):
            os.killpg(tune.pid, signal.SIGKILL)
        tune.wait(timeout=30)
    line = _one_line(err)
    assert tune.returncode == 130 and "interrupted by SIGINT" in line and str(checkpoint) in line
    assert 2 <= _iterations(checkpoint) < 400
