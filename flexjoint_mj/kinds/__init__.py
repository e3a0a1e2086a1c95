"""Controller kinds: one record per kind, a registry, and the parameter files.

- :mod:`.base`: :class:`ControllerKind` (what a kind is) and :class:`TwinLaw` (how the
  batched twin evaluates it);
- :mod:`.registry`: :func:`get_kind`, :func:`kind_names`, :func:`register_kind`, and
  plug-in kinds from the entry-point group ``flexjoint_mj.controllers``;
- :mod:`.files`: parameter files of every kind (:func:`load_controller`,
  :func:`save_controller`);
- :mod:`.generic`: :func:`joint_law_kind`, a whole kind from a per-joint law and its
  named parameters, and :class:`JointLawController`, the controller of such kinds
  (what most plug-ins need);
- :mod:`.builtin`: the package's own kinds ``t1``, ``it2`` and ``pd``, registered on
  first use of the registry.
"""

from flexjoint_mj.kinds.base import ControllerKind, TwinLaw
from flexjoint_mj.kinds.files import (
    ParameterFileError,
    controller_from_dict,
    controller_model,
    controller_to_dict,
    file_data,
    load_controller,
    save_controller,
    with_feedforward,
    with_model,
)
from flexjoint_mj.kinds.generic import JointLawController, joint_law_kind
from flexjoint_mj.kinds.registry import (
    ENTRY_POINT_GROUP,
    KindError,
    get_kind,
    kind_names,
    kind_of,
    register_kind,
)

__all__ = [
    "ControllerKind",
    "TwinLaw",
    "joint_law_kind",
    "JointLawController",
    "ENTRY_POINT_GROUP",
    "KindError",
    "get_kind",
    "kind_names",
    "kind_of",
    "register_kind",
    "ParameterFileError",
    "controller_from_dict",
    "controller_model",
    "controller_to_dict",
    "file_data",
    "load_controller",
    "save_controller",
    "with_feedforward",
    "with_model",
]
