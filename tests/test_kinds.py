"""Controller kinds: every built-in kind's pieces agree; the registry and plug-in loading."""

import importlib.metadata
import json

import numpy as np
import pytest

from flexjoint_mj.kinds import (
    ControllerKind,
    KindError,
    controller_from_dict,
    get_kind,
    kind_names,
    registry,
)
from flexjoint_mj.search_space import search_space

BUILTIN = ("t1", "it2", "pd", "lqr")
# Law agreement: the compiled law and the numpy law evaluate the same fuzzy inference
# and PD arithmetic; the fuzzy paths differ in their order of summation (the numpy
# path normalises firings in a batch), which costs a few ulps of the +-40 V output.
LAW_ATOL_V = 1e-11


def test_builtin_kinds_are_registered_first():
    assert kind_names()[:len(BUILTIN)] == BUILTIN
    for name in BUILTIN:
        kind = get_kind(name)
        assert kind.name == name
        assert kind.dims == search_space(name).dims == len(kind.names)


@pytest.mark.parametrize("name", BUILTIN)
def test_vector_file_and_box_round_trip(name):
    kind = get_kind(name)
    space = kind.search_space()
    vectors = space.decode(np.random.default_rng(4).uniform(size=(5, space.dims)))
    kind.check_vectors(vectors)  # every point of the box is a valid controller
    for vector in vectors:
        controller = kind.from_vector(vector, **kind.option_values())
        assert controller.kind == name
        assert np.array_equal(controller.to_vector(), vector)
        # Exact: JSON keeps every float64.
        again = controller_from_dict(json.loads(json.dumps(controller.to_dict())))
        assert np.array_equal(again.to_vector(), vector)
        assert again.options() == controller.options()


@pytest.mark.parametrize("name, options", [("t1", {}), ("it2", {"type_reduction": "km"}),
                                           ("it2", {"type_reduction": "nie-tan"}),
                                           ("pd", {"gravity_compensation": True})])
def test_compiled_law_equals_numpy_law_and_per_step_controller(name, options):
    """Three evaluations of one kind agree: its compiled joint law, its batched numpy law
    and the per-step controller object (the twin's and the per-step loop's paths)."""
    kind = get_kind(name)
    values = kind.option_values(**options)
    law = kind.twin_law(**values)
    space = kind.search_space()
    rng = np.random.default_rng(7)
    rows = space.decode(rng.uniform(size=(20, space.dims))).reshape(20, 2, -1)
    q_ref = rng.uniform(-1.0, 1.0, 2)
    dq_ref = rng.uniform(-1.0, 1.0, 2)
    q = rng.uniform(-1.0, 1.0, (20, 2))
    dq = rng.uniform(-2.0, 2.0, (20, 2))
    u_kind = law.joint_inputs(q_ref[None, :], dq_ref[None, :])[0]
    limit, period = 40.0, 1e-3
    state = np.zeros((20, 2, law.state_size))
    expected = law.numpy(rows, q_ref - q, dq_ref - dq, u_kind, limit, period, state)
    work = np.empty(law.work_shape)
    compiled = np.array([[law.compiled(np.ascontiguousarray(rows[b, j]), q_ref[j] - q[b, j],
                                       dq_ref[j] - dq[b, j], u_kind[j], limit, period,
                                       law.mode, np.array(law.ints), np.array(law.floats),
                                       np.zeros(max(law.state_size, 1)), work)
                          for j in range(2)] for b in range(20)])
    np.testing.assert_allclose(compiled, expected, rtol=0, atol=LAW_ATOL_V)
    for b in range(20):
        controller = kind.from_vector(rows[b].ravel(), **values)
        np.testing.assert_allclose(controller(q_ref, dq_ref, q[b], dq[b]), expected[b],
                                   rtol=0, atol=LAW_ATOL_V)
    assert np.all(np.abs(expected) <= limit)


def test_options_are_checked():
    with pytest.raises(ValueError, match="no option gravity_compensation"):
        get_kind("it2").option_values(gravity_compensation=True)
    with pytest.raises(ValueError, match="centroid"):
        get_kind("it2").option_values(type_reduction="centroid")
    assert get_kind("it2").fast_options(type_reduction="ekm")["type_reduction"] == "exact"
    assert get_kind("pd").fast_options() == get_kind("pd").option_values()


def _demo_kind(name="demo"):
    pd = get_kind("pd")
    return ControllerKind(name=name, description="demo", per_joint_names=("kp", "kd"),
                          from_vector=pd.from_vector, from_dict=pd.from_dict,
                          search_space=pd.search_space, twin_law=pd.twin_law,
                          check_vectors=pd.check_vectors, options=pd.options)


@pytest.fixture
def fresh_registry(monkeypatch):
    """An empty registry that loads the built-ins and the given entry points again."""
    monkeypatch.setattr(registry, "_KINDS", {})
    monkeypatch.setattr(registry, "_BROKEN", {})
    monkeypatch.setattr(registry, "_loaded", False)

    def use(entries):
        monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                            lambda group: [e for e in entries if e.group == group])
    return use


def test_register_kind_and_unknown_names(fresh_registry):
    fresh_registry([])
    demo = registry.register_kind(_demo_kind())
    assert get_kind("demo") is demo
    assert kind_names() == BUILTIN + ("demo",)
    with pytest.raises(KindError, match="already registered"):
        registry.register_kind(_demo_kind())
    with pytest.raises(KindError, match="unknown controller kind 'nope'; known: t1, it2, pd"):
        get_kind("nope")
    with pytest.raises(ValueError, match="lower-case"):
        _demo_kind("Bad Name")


def _entry(name, value):
    return importlib.metadata.EntryPoint(name=name, value=value,
                                         group=registry.ENTRY_POINT_GROUP)


def test_plugin_kinds_load_from_entry_points(fresh_registry, monkeypatch, tmp_path):
    module = tmp_path / "demo_plugin.py"
    module.write_text(
        "from flexjoint_mj.kinds import get_kind\n"
        "from flexjoint_mj.kinds.base import ControllerKind\n"
        "pd = get_kind('pd')\n"
        "KIND = ControllerKind(name='demo', description='demo', per_joint_names=('kp', 'kd'),\n"
        "    from_vector=pd.from_vector, from_dict=pd.from_dict, search_space=pd.search_space,\n"
        "    twin_law=pd.twin_law, check_vectors=pd.check_vectors, options=pd.options)\n"
        "NOT_A_KIND = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    fresh_registry([_entry("demo", "demo_plugin:KIND"),
                    _entry("missing", "no_such_module_anywhere:KIND"),
                    _entry("three", "demo_plugin:NOT_A_KIND"),
                    _entry("other", "demo_plugin:KIND"),
                    _entry("t1", "demo_plugin:KIND")])
    assert kind_names() == BUILTIN + ("demo",)
    assert get_kind("demo").description == "demo"
    with pytest.raises(KindError, match=r"entry point missing = 'no_such_module_anywhere:KIND'.*"
                                        r"failed to load: ModuleNotFoundError"):
        get_kind("missing")
    with pytest.raises(KindError, match="is a int, not a flexjoint_mj.kinds.ControllerKind"):
        get_kind("three")
    with pytest.raises(KindError, match="defines kind 'demo': name them alike"):
        get_kind("other")
    # A plug-in cannot replace a built-in kind.
    assert get_kind("t1").description.startswith("type-1")
    # The failure of a broken plug-in reaches a parameter file that names it, as one line.
    with pytest.raises(ValueError, match="controller = 'missing': entry point missing"):
        controller_from_dict({"controller": "missing"})


@pytest.mark.parametrize("name", BUILTIN)
def test_feedforward_travels_with_the_file(name, tmp_path):
    from flexjoint_mj.kinds import load_controller, save_controller, with_feedforward

    kind = get_kind(name)
    space = kind.search_space()
    controller = kind.from_vector(space.decode(np.full(space.dims, 0.4)), **kind.option_values())
    assert controller.feedforward == "none"
    save_controller(controller, tmp_path / "plain.json")
    assert "feedforward" not in json.loads((tmp_path / "plain.json").read_text())
    with_ff = with_feedforward(controller, "flatness")
    save_controller(with_ff, tmp_path / "ff.json")
    assert json.loads((tmp_path / "ff.json").read_text())["feedforward"] == "flatness"
    loaded = load_controller(tmp_path / "ff.json")
    assert loaded.feedforward == "flatness"
    assert np.array_equal(loaded.to_vector(), controller.to_vector())
    data = json.loads((tmp_path / "ff.json").read_text())
    data["feedforward"] = "sideways"
    with pytest.raises(ValueError, match="feedforward = 'sideways'"):
        controller_from_dict(data)
    # The planned start: "feedforward" keeps its two values, "feedforward_start" says it.
    save_controller(with_feedforward(controller, "flatness+start"), tmp_path / "start.json")
    data = json.loads((tmp_path / "start.json").read_text())
    assert (data["feedforward"], data["feedforward_start"]) == ("flatness", "planned")
    assert load_controller(tmp_path / "start.json").feedforward == "flatness+start"
    assert "feedforward_start" not in json.loads((tmp_path / "ff.json").read_text())
    for start, mode, message in (("sideways", "flatness", "feedforward_start = 'sideways'"),
                                 ("planned", "none", "needs feedforward 'flatness'")):
        with pytest.raises(ValueError, match=message):
            controller_from_dict({**data, "feedforward": mode, "feedforward_start": start})
    # "reference" (the default) is the flatness feed-forward itself
    assert controller_from_dict({**data, "feedforward_start": "reference"}).feedforward \
        == "flatness"


@pytest.mark.parametrize("name", ["t1", "it2"])
def test_a_fuzzy_kind_plots_what_its_parameters_mean(name, tmp_path):
    from PIL import Image

    from flexjoint_mj.controllers import shipped_controller

    kind = get_kind(name)
    path = tmp_path / "mf.png"
    kind.plot_parameters(shipped_controller(name, "tracking"), path)
    with Image.open(path) as image:  # a drawn figure, not an empty canvas
        low, high = image.convert("L").getextrema()
        assert image.format == "PNG" and high - low > 100
    # A kind without such a figure says so with None.
    assert get_kind("pd").plot_parameters is None
