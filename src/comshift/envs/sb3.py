"""The vector environment as a Stable-Baselines3 ``VecEnv`` (``pip install 'comshift[learn]'``).

:class:`ComshiftSB3VecEnv` is a thin adapter over one
:class:`~comshift.envs.vector.ComshiftVectorEnv` in ``SAME_STEP`` autoreset (SB3's own rule):
the step that ends a slot's episode returns the next episode's first observation, the last one
in ``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` True where the
scenario's end cut the episode (not a failure), ``done`` = terminated or truncated. It behaves as
SB3's ``DummyVecEnv`` over single :class:`~comshift.envs.single.ComshiftEnv` seeded the same
(tested step for step), at the compiled kernel's rate: the step builds no Gymnasium info (only
the ended slots get a dict with their ``outcome``).

``seed(s)`` seeds slot i with s + i at the next ``reset()``; reset options
(``set_options``) must be the same for every slot (one task).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices
except ImportError as exc:  # pragma: no cover - the optional extra is missing
    raise ImportError("comshift.envs.sb3 needs Stable-Baselines3: "
                      "pip install 'comshift[learn]'") from exc

from gymnasium.vector import AutoresetMode

from comshift.envs.vector import ComshiftVectorEnv
from comshift.errors import ComshiftInputError


class ComshiftSB3VecEnv(VecEnv):
    """``num_envs`` vehicles of one task as an SB3 ``VecEnv`` (see the module's docstring).

    Args:
        num_envs: number of vehicles N.
        scenario, action: as :class:`~comshift.envs.vector.ComshiftVectorEnv`.
        **kwargs: the vector environment's other keywords (``autoreset_mode`` is SAME_STEP).

    Attributes:
        venv: the :class:`~comshift.envs.vector.ComshiftVectorEnv` stepped.

    Raises:
        ComshiftInputError: a bad keyword, or an ``autoreset_mode`` other than SAME_STEP.
    """

    def __init__(self, num_envs: int, scenario: str = "push_map", action: str = "high",
                 **kwargs: Any) -> None:
        mode = kwargs.pop("autoreset_mode", AutoresetMode.SAME_STEP)
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP.value):
            raise ComshiftInputError(f"autoreset_mode={mode!r}: SB3 restarts an episode in the "
                                     "step that ends it (SAME_STEP only)")
        self.venv = ComshiftVectorEnv(num_envs, scenario, action,
                                      autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        self._actions: np.ndarray | None = None
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)

    def reset(self) -> np.ndarray:
        """Start every slot's episode (seeds and options set before apply once).

        Returns:
            (N, OBS_SIZE) float32 observations.
        """
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        opts = self._options[0] if self._options else {}
        if any(o != opts for o in self._options):
            raise ComshiftInputError("ComshiftSB3VecEnv.set_options: one task, one set of reset "
                                     "options for every slot")
        obs, _ = self.venv.reset(seed=seeds, options=dict(opts) or None)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the (N, action size) actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every slot with the actions of :meth:`step_async`.

        Returns:
            (obs (N, OBS_SIZE) float32, rewards (N,) float32, dones (N,) bool, infos: N dicts,
            an ended slot's with ``terminal_observation``, ``TimeLimit.truncated``,
            ``outcome``).
        """
        rew, te, tr, ended, final = self.venv._step(self._actions, final_info=False)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if final is not None:
            for j, i in enumerate(np.flatnonzero(ended)):
                infos[i] = {"terminal_observation": final["final_obs"][i],
                            "TimeLimit.truncated": bool(tr[i] and not te[i]),
                            "outcome": final["final_outcome"][j]}
        return self.venv._obs.copy(), rew.astype(np.float32), ended, infos

    def close(self) -> None:
        """Close the vector environment."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No rendering: one None per slot."""
        return [None] * self.num_envs

    # the slots share one vector environment: attributes and methods are the vector env's
    def _count(self, indices: VecEnvIndices) -> int:
        return len(list(self._get_indices(indices)))

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector environment's attribute, once per slot asked."""
        return [getattr(self.venv, attr_name)] * self._count(indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the vector environment's attribute (shared by every slot)."""
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call the vector environment's method once; its result, once per slot asked."""
        out = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [out] * self._count(indices)

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No slot is wrapped (False each)."""
        return [False] * self._count(indices)


__all__ = ["ComshiftSB3VecEnv"]
