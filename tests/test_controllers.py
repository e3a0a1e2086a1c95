"""Every controller kind through one loader: files with provenance, presets, shipped tunings."""

import json

import numpy as np
import pytest

from flexjoint_mj import controllers
from flexjoint_mj.baselines import PDController
from flexjoint_mj.fuzzy.presets import preset


def _kinds():
    return {
        "t1": preset("table3-inverse-k2", "t1"),
        "it2": preset("table3-inverse-k2", "it2"),
        "pd": PDController.from_vector([20.0, 2.0, 10.0, 1.0], gravity_compensation=True),
    }


@pytest.mark.parametrize("kind", ["t1", "it2", "pd"])
def test_file_round_trip_with_provenance(kind, tmp_path):
    controller = _kinds()[kind]
    path = tmp_path / f"{kind}.json"
    meta = {"command": "python -m flexjoint_mj.tune", "seed": 3}
    controllers.save_controller(controller, path, meta=meta)
    assert json.loads(path.read_text())["meta"] == meta
    loaded = controllers.load_controller(path)
    assert loaded.kind == kind
    # Exact: JSON keeps 17 significant digits, which round-trips every float64.
    np.testing.assert_array_equal(loaded.to_vector(), controller.to_vector())


def test_bad_meta_refused(tmp_path):
    path = tmp_path / "bad.json"
    data = _kinds()["pd"].to_dict()
    data["meta"] = [1, 2]
    path.write_text(json.dumps(data))
    with pytest.raises(controllers.ParameterFileError, match="meta"):
        controllers.load_controller(path)


def test_every_kind_registered():
    assert set(controllers.controller_kinds()) >= {"t1", "it2", "pd"}


def test_resolve_controller_choices(tmp_path):
    path = tmp_path / "pd.json"
    controllers.save_controller(_kinds()["pd"], path)
    assert controllers.resolve_controller(None, params_file=path).kind == "pd"
    assert controllers.resolve_controller("t1", preset_name="table3").kind == "t1"
    with pytest.raises(ValueError, match="holds a 'pd' controller"):
        controllers.resolve_controller("it2", params_file=path)
    with pytest.raises(ValueError, match="not both"):
        controllers.resolve_controller("it2", params_file=path, preset_name="table3")
    with pytest.raises(ValueError, match="fuzzy"):
        controllers.resolve_controller("pd", preset_name="table3")


def test_missing_shipped_tuning_says_what_to_do(monkeypatch, tmp_path):
    monkeypatch.setattr(controllers, "TUNED_DIR", tmp_path)
    with pytest.raises(controllers.ParameterFileError, match="--params FILE or --preset"):
        controllers.shipped_controller("it2")
