"""The flexible-joint robot as a Gymnasium environment (the optional ``[gym]`` extra).

Importing this package registers the environment ids with Gymnasium
(:func:`register_envs`): ``flexjoint_mj/FlexJoint-v0`` (keyword ``scenario``, default
``"tracking"``) and one per registered scenario, ``flexjoint_mj/FlexJoint<Name>-v0``
(``FlexJointSetpoint-v0``, ``FlexJointTracking-v0``, ``FlexJointSine-v0``), each with the
single environment :class:`FlexJointEnv` and the compiled vector environment
:class:`FlexJointVectorEnv` (``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")``). :func:`as_policy` runs any controller of the package through
the environment as ``simulate`` runs it. docs/gym.md has the spaces, the reward, the
termination and an example.

Modules: :mod:`.settings` (the keywords as one frozen record), :mod:`.kernels` (one
compiled step of N environments), :mod:`.engine` (their arrays), :mod:`.env`,
:mod:`.vector`, :mod:`.policy`, :mod:`.render`.
"""

from __future__ import annotations

import re

try:
    import gymnasium
except ImportError as error:  # the optional extra is not installed
    raise ImportError(f"flexjoint_mj.gym needs Gymnasium ({error}): install the extra, "
                      "pip install 'flexjoint_mj[gym]'") from None

from flexjoint_mj.gym.env import FlexJointEnv  # noqa: E402  (after the check above)
from flexjoint_mj.gym.policy import ControllerPolicy, as_policy  # noqa: E402
from flexjoint_mj.gym.settings import (  # noqa: E402
    FEEDFORWARD_FIELDS,
    OBSERVATION_FIELDS,
    EnvSettings,
    RewardWeights,
    TerminationLimits,
    env_settings,
)
from flexjoint_mj.gym.vector import FlexJointVectorEnv  # noqa: E402

__all__ = ["FlexJointEnv", "FlexJointVectorEnv", "as_policy", "ControllerPolicy",
           "EnvSettings", "RewardWeights", "TerminationLimits", "env_settings",
           "OBSERVATION_FIELDS", "FEEDFORWARD_FIELDS", "register_envs", "env_ids",
           "NAMESPACE", "GENERIC_ID"]

NAMESPACE = "flexjoint_mj"
GENERIC_ID = f"{NAMESPACE}/FlexJoint-v0"
"""The id that takes the scenario as a keyword."""

_ENTRY = "flexjoint_mj.gym.env:FlexJointEnv"
_VECTOR_ENTRY = "flexjoint_mj.gym.vector:FlexJointVectorEnv"


def _scenario_id(name: str) -> str:
    """``tracking`` -> ``flexjoint_mj/FlexJointTracking-v0`` (letters and digits kept)."""
    words = [w for w in re.split(r"[^0-9A-Za-z]+", name) if w]
    return f"{NAMESPACE}/FlexJoint{''.join(w[:1].upper() + w[1:] for w in words)}-v0"


def env_ids() -> dict[str, str | None]:
    """Return every id this package registers and the scenario it fixes (None: a keyword)."""
    from flexjoint_mj.scenarios import scenario_names

    ids: dict[str, str | None] = {GENERIC_ID: None}
    for name in scenario_names():
        ids[_scenario_id(name)] = name
    return ids


def register_envs() -> None:
    """Register the ids with Gymnasium (those registered already are left as they are).

    The ``gymnasium.envs`` entry point of the distribution names this function; a
    scenario registered after the first call gets its id at the next call.
    """
    for env_id, scenario in env_ids().items():
        if env_id in gymnasium.registry:
            continue
        kwargs = {"scenario": "tracking" if scenario is None else scenario}
        gymnasium.register(id=env_id, entry_point=_ENTRY, vector_entry_point=_VECTOR_ENTRY,
                           kwargs=kwargs, disable_env_checker=False)


register_envs()
