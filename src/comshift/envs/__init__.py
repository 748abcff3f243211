"""Gymnasium environments over the closed loop (``pip install 'comshift[gym]'``).

Importing this package registers, with Gymnasium:

* ``comshift/Push-v2``: the ``push_map`` scenario (approach, contact at dp = 0.4 m, plate to its
  target, hold a push depth), the ``hold`` push reward (the force held without sliding,
  saturating or tipping; :mod:`comshift.envs.core`);
* ``comshift/Hover-v2``: the ``hover`` scenario (free flight at 1 m), hover reward.

Both default to the reference plant (``engine="reference"``) and 25 control periods per step
(``periods=25``: 0.1 s at 250 Hz), written in the spec's kwargs (``env.spec.kwargs``), with
actions in [-1, 1] (``action_scale="unit"``) and a bounded float32 observation. ``-v1`` (the
definition before: actions in the physical box, the push force however held) stays registered
with ``action_scale="physical"``, ``reward="force"``.

The version follows the environment's definition (scenario, observation, action, reward): any
change of one bumps it. Make one with ``gymnasium.make("comshift/Push-v2", action="high")``
(after ``import comshift.envs``, or as ``gymnasium.make("comshift.envs:comshift/Push-v2")``), a
vector of N vehicles stepped in one compiled kernel with
``gymnasium.make_vec("comshift/Push-v2", num_envs=N)`` (the ``vector_entry_point``) or
:class:`~comshift.envs.vector.ComshiftVectorEnv`, and a Stable-Baselines3 ``VecEnv`` of it with
:func:`sb3_vec_env` (``pip install 'comshift[learn]'``). The keywords, observation, rewards and
terminations are documented in :mod:`comshift.envs.core` and
:class:`~comshift.envs.single.ComshiftEnv`.
"""

from __future__ import annotations

from typing import Any

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the optional extra is missing
    raise ImportError("comshift.envs needs Gymnasium: pip install 'comshift[gym]'") from exc

from comshift.envs.core import STEP_PERIODS

#: Registered ids and their keywords (the defaults written out, so that ``spec`` states them).
ENVS: dict[str, dict[str, Any]] = {
    "comshift/Push-v2": {"scenario": "push_map", "engine": "reference",
                         "periods": STEP_PERIODS, "action_scale": "unit", "reward": "hold"},
    "comshift/Hover-v2": {"scenario": "hover", "engine": "reference", "periods": STEP_PERIODS,
                          "action_scale": "unit", "reward": "hold"},
    "comshift/Push-v1": {"scenario": "push_map", "engine": "reference",
                         "periods": STEP_PERIODS, "action_scale": "physical", "reward": "force"},
    "comshift/Hover-v1": {"scenario": "hover", "engine": "reference", "periods": STEP_PERIODS,
                          "action_scale": "physical", "reward": "force"},
}


def register() -> None:
    """Register :data:`ENVS` with Gymnasium (again after a registry reset; idempotent)."""
    for env_id, kwargs in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="comshift.envs.single:ComshiftEnv",
                               vector_entry_point="comshift.envs.vector:ComshiftVectorEnv",
                               kwargs=dict(kwargs))


def sb3_vec_env(num_envs: int = 8, scenario: str = "push_map", action: str = "high",
                **kwargs: Any) -> Any:
    """A Stable-Baselines3 ``VecEnv`` of ``num_envs`` vehicles in one compiled kernel.

    ``PPO("MlpPolicy", comshift.envs.sb3_vec_env(16))`` trains on it as on SB3's own
    ``DummyVecEnv`` (:class:`comshift.envs.sb3.ComshiftSB3VecEnv`; needs
    ``pip install 'comshift[learn]'``).

    Args:
        num_envs: number of vehicles N.
        scenario: bundled scenario name or YAML file.
        action: ``high``, ``residual`` or ``low``.
        **kwargs: the other keywords of :class:`~comshift.envs.vector.ComshiftVectorEnv`
            (not ``autoreset_mode``: SB3 restarts in the same step).
    """
    from comshift.envs.sb3 import ComshiftSB3VecEnv

    return ComshiftSB3VecEnv(num_envs, scenario, action, **kwargs)


register()

__all__ = ["ENVS", "register", "sb3_vec_env"]
