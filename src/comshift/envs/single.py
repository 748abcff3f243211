"""One vehicle as a Gymnasium environment (``comshift/Push-v1``, ``comshift/Hover-v1``).

The episode is a run of the task's scenario (:mod:`comshift.envs.core`): every
:meth:`ComshiftEnv.reset` resolves and packs a fresh vehicle (draws and noise seed from the
environment's generator), every :meth:`ComshiftEnv.step` writes the action into the vehicle's
ACTION block and advances it ``periods`` control periods through the very kernel
:func:`comshift.sim.run.run` uses (:func:`comshift.sim.run.stepper`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from comshift.envs import core
from comshift.errors import ComshiftInputError
from comshift.sim import loop as lp
from comshift.sim.log import frame, new_log
from comshift.sim.run import stepper


class ComshiftEnv(gym.Env):
    """A comshift scenario as a Gymnasium environment.

    Args:
        scenario: bundled scenario name, YAML file or ``Scenario`` (``push_map`` for
            ``comshift/Push-v1``, ``hover`` for ``comshift/Hover-v1``).
        action: the action interface: ``high`` ([dp m, plate target m] with a wall, [plate
            target m] without), ``residual`` (on the paper's law, which follows the scenario's
            schedule; see ``residual``) or ``low`` (8 rotor speeds / omega_max in [0, 1], tilt
            in [-1, 1] over the servo range; the controller's rotor and tilt commands are
            replaced).
        action_scale: ``unit`` (default: every entry a float32 in [-1, 1], mapped affinely
            onto the physical box, ``-1`` its low end; :func:`comshift.envs.core.to_physical`)
            or ``physical`` (the physical box, float32). The physical box is
            ``info["action_low"]``, ``info["action_high"]`` at reset and the physical action
            applied is ``info["action_physical"]`` at every step.
        reward: the push task's reward: ``hold`` (default: the push force counted only while
            the tip is stuck, friction carries little, the rotors keep thrust margin and the
            body is level; a termination costs an episode's worth) or ``force`` (the force
            however held, ``-v1``); :mod:`comshift.envs.core`.
        engine: ``reference`` (default: the fast plant) or ``mujoco``.
        periods: control periods per step (default 25: 0.1 s at 250 Hz).
        sets: fixed overrides of every episode (``comshift simulate --set`` keys).
        draws: domain randomisation, ``comshift sweep --draw`` texts, drawn per reset.
        params_file: platform parameter YAML.
        residual_m: bound of the set-point residual [m].
        residual_plate_m: bound of the plate-target residual [m].
        residual: what ``action="residual"`` adds. ``setpoint`` (default): 4 numbers in
            [-1, 1], the set-point residual times ``residual_m`` along x, y, z of W and the
            plate-target residual times ``residual_plate_m``. ``wrench``: 5 numbers in [-1, 1],
            [F_x, F_z] times ``residual_force_n`` [N] and [Gamma_x, Gamma_y, Gamma_z] times
            ``residual_torque_nm`` [N m], in the body frame B, added to the law's commanded
            wrench [F1*, 0, F3*, Gamma*] before the tilt formula and the allocation
            (:func:`comshift.control.law.ctrl_step`; no F_y: the rotors thrust in the x-z
            plane of B; in NAVIGATION the tilt stays 0, so F_x goes to the allocation's
            residual).
        residual_force_n: bound of the wrench residual's forces [N] (default 2).
        residual_torque_nm: bound of the wrench residual's torques [N m] (default 0.2).
        record: keep the log rows (:meth:`log`).
        render_mode: ``rgb_array`` or None.

    Raises:
        ComshiftInputError: a bad keyword (one line naming it and the rule).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: str = "push_map", action: str = "high", *,
                 action_scale: str = "unit", reward: str = "hold", engine: str = "reference",
                 periods: int = core.STEP_PERIODS,
                 sets: Mapping[str, Any] | None = None, draws: Sequence[str] = (),
                 params_file: str | None = None, residual_m: float = core.RESIDUAL_M,
                 residual_plate_m: float = core.RESIDUAL_PLATE_M, residual: str = "setpoint",
                 residual_force_n: float = core.RESIDUAL_FORCE_N,
                 residual_torque_nm: float = core.RESIDUAL_TORQUE_NM, record: bool = True,
                 render_mode: str | None = None) -> None:
        self.task = core.make_task(scenario, action=action, action_scale=action_scale,
                                   reward=reward, engine=engine, periods=periods, sets=sets,
                                   draws=draws,
                                   params_file=params_file, residual_m=residual_m,
                                   residual_plate_m=residual_plate_m, residual=residual,
                                   residual_force_n=residual_force_n,
                                   residual_torque_nm=residual_torque_nm)
        lo, hi = self.task.space_low_high
        self.action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                       dtype=np.float32)
        self.observation_space = spaces.Box(core.OBS_LOW, core.OBS_HIGH, dtype=np.float32)
        self.render_mode = render_mode
        self.record = record
        self._veh: Any = None
        self._renderer: Any = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: a new vehicle at the scenario's initial state.

        Args:
            seed: seeds the environment's generator (draws and noise seed of this and the
                following episodes).
            options: ``sets`` (this episode's overrides) and ``noise_seed`` (see
                :func:`comshift.envs.core.new_vehicle`).

        Returns:
            (observation (OBS_SIZE,) float32, info: the truth, ``outcome`` ``"running"``,
            ``draws``, the physical action box ``action_low``, ``action_high``).

        Raises:
            ComshiftInputError: bad options (:func:`comshift.envs.core.check_options`).
        """
        core.check_seed(seed)
        options = core.check_options(options)
        super().reset(seed=seed)
        self._veh, self._draws = core.new_vehicle(self.task, self.np_random, options,
                                                  record=self.record)
        self._log = new_log(self._veh.n_ctrl) if self.record else np.zeros((1, lp.LOG.size))
        self._advance = stepper(self._veh, self._log, self.task.periods)
        self._warned = False
        rows = self._veh.row[None, :]
        self._done = False
        info = self._info(rows)
        info["action_low"], info["action_high"] = self.task.action_low_high
        return core.observe(rows)[0], info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Run ``periods`` control periods with ``action`` held (clipped to the space).

        Returns:
            (observation, reward, terminated, truncated, info): info has the truth, the
            ``outcome`` (``"running"`` until the episode ends, then the run's outcome),
            ``draws`` and ``action_physical`` (the physical action applied, before clipping).

        Raises:
            ComshiftInputError: (a ``ValueError``) an action of another shape than the space's,
                or with entries that are not finite numbers (:func:`comshift.envs.core.
                check_action`).
        """
        if self._veh is None:
            raise ComshiftInputError("step: call reset() before step()")
        a = core.to_physical(self.task, core.check_action(self.task, action))
        rows = self._veh.row[None, :]
        core.set_action(rows, self.task, a[None, :])
        k_end = int(core.step_end(rows, self.task)[0])
        status = self._advance(k_end)
        self._warned = self._warned or status == lp.ST_WARNING
        warned = np.array([self._warned])
        terminated, truncated = core.finished(rows, warned)
        rew = core.reward(rows, self.task, terminated)
        self._done = bool(terminated[0] or truncated[0])
        info = self._info(rows)
        info["action_physical"] = a
        return (core.observe(rows)[0], float(rew[0]), bool(terminated[0]), bool(truncated[0]),
                info)

    def render(self) -> np.ndarray | None:
        """An RGB frame (240, 320, 3) of the vehicle through ``mujoco.Renderer``.

        The camera is the one of ``comshift simulate --video``
        (:func:`comshift.sim.video.plant_camera`: from the side, along the wall's surface,
        following the vehicle). Needs an OpenGL back end (``MUJOCO_GL=egl`` or ``osmesa``).
        On the reference plant the MuJoCo model is posed at the true state (body pose, tilt,
        plate).

        Raises:
            ComshiftInputError: no OpenGL back end here (the reason, in one line).
        """
        if self.render_mode != "rgb_array" or self._veh is None:
            return None
        import mujoco

        from comshift.sim.video import VISUAL_GROUPS, gl_unavailable_reason, plant_camera

        if self._renderer is None and (reason := gl_unavailable_reason()) is not None:
            raise ComshiftInputError(f"render_mode='rgb_array': {reason}")

        plant = self._veh.plant
        if plant is None:  # reference: a MuJoCo model posed at the truth
            from comshift.model.rotations import R_to_quat
            from comshift.sim.mujoco_plant import MujocoPlant
            from comshift.sim.phases import wall_of
            from comshift.sim.setup import contact_params
            from comshift.sim.state import InitialState

            setup = self._veh.setup
            tr = self._veh.truth
            init = InitialState(p_WB=tuple(tr.p_WB), q_WB=tuple(R_to_quat(tr.R_WB)),
                                tilt_rad=tr.tilt_rad, plate_l_m=tr.plate_l_m)
            wall = wall_of(setup.scenario) if setup.scenario.wall.enabled else None
            plant = MujocoPlant(contact_params(setup), 1.0 / setup.scenario.physics_rate_hz,
                                init, wall)
        if self._renderer is None:
            self._renderer = mujoco.Renderer(plant.model, 240, 320)
        pose = plant_camera(plant.model, plant.data, plant.params.tip_x_m)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = pose.lookat
        cam.distance, cam.azimuth, cam.elevation = (pose.distance_m, pose.azimuth_deg,
                                                    pose.elevation_deg)
        opt = mujoco.MjvOption()
        opt.geomgroup[:] = 0
        opt.geomgroup[list(VISUAL_GROUPS)] = 1
        self._renderer.update_scene(plant.data, cam, opt)
        return self._renderer.render()

    def close(self) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ extras
    def scheduled_action(self) -> np.ndarray:
        """The high-level action that follows the scenario's own schedule at the next period.

        In the agent's units (``action_scale``). With ``periods=1`` and this action at every
        step the episode is the scenario's run (``comshift simulate``) to round-off.
        """
        return core.from_physical(self.task, core.scheduled_action(self._veh.row,
                                                                   self._veh.table, self.task))

    def log(self) -> Any:
        """The episode's log so far (a DataFrame of :data:`comshift.sim.log.COLUMNS`)."""
        if not self.record:
            raise RuntimeError("record=False: no log kept")
        return frame(self._log[:int(self._veh.row[lp.V.ls + lp.LS.rows])])

    def _info(self, rows: np.ndarray) -> dict[str, Any]:
        info: dict[str, Any] = {k: v[0] for k, v in core.truth_info(rows).items()}
        info["outcome"] = (core.outcome_names(rows, np.array([self._warned]))[0] if self._done
                           else "running")
        info["draws"] = dict(self._draws)
        return info
