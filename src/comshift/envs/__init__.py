"""Gymnasium environments over the closed loop (``pip install 'comshift[gym]'``).

Importing this package registers, with Gymnasium:

* ``comshift/Push-v1``: the ``push_map`` scenario (approach, contact at dp = 0.4 m, plate to its
  target, hold a push depth), push reward;
* ``comshift/Hover-v1``: the ``hover`` scenario (free flight at 1 m), hover reward.

The version follows the environment's definition (scenario, observation, action, reward): any
change of one bumps it. Make one with ``gymnasium.make("comshift/Push-v1", action="high")``
(after ``import comshift.envs``, or as ``gymnasium.make("comshift.envs:comshift/Push-v1")``), a
vector of N vehicles stepped in one compiled kernel with
``gymnasium.make_vec("comshift/Push-v1", num_envs=N, vectorization_mode="vector_entry_point")``
or :class:`~comshift.envs.vector.ComshiftVectorEnv`. The keywords, observation, rewards and
terminations are documented in :mod:`comshift.envs.core` and
:class:`~comshift.envs.single.ComshiftEnv`.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the optional extra is missing
    raise ImportError("comshift.envs needs Gymnasium: pip install 'comshift[gym]'") from exc

#: Registered ids and their keywords.
ENVS = {
    "comshift/Push-v1": {"scenario": "push_map"},
    "comshift/Hover-v1": {"scenario": "hover"},
}


def register() -> None:
    """Register :data:`ENVS` with Gymnasium (again after a registry reset; idempotent)."""
    for env_id, kwargs in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="comshift.envs.single:ComshiftEnv",
                               vector_entry_point="comshift.envs.vector:ComshiftVectorEnv",
                               kwargs=dict(kwargs))


register()

__all__ = ["ENVS", "register"]
