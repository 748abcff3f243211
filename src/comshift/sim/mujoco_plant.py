"""MuJoCo plant: the generated MJCF model stepped by MuJoCo, behind the reference plant's interface.

Commands arrive as rotor speeds, tilt and plate position, as for the reference plant: rotor speed
commands become thrust controls k_t,i Omega^2 (MuJoCo filters them with the motor time constant),
the tilt command is rate-limited here before MuJoCo's servo, and the plate target is rate-limited
here (the lead screw's speed) before MuJoCo's stiff lead-screw actuator. The true contact force is
read from MuJoCo's contact forces between the tip and the wall, expressed in W.

With a wall, the compiled model carries one sensor more than the exported MJCF (:attr:`xml`):
a MuJoCo contact sensor ``tip_wall_force`` (the net force of the wall on the tip, in W), which the
compiled closed loop (:mod:`comshift.vec.mj`) reads instead of walking MuJoCo's contact list.
Sensors do not act on the dynamics; :meth:`MujocoPlant.contact_force_W` stays the reference and
tests hold the two equal.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from comshift.model.rotations import quat_to_R
from comshift.model.wrench import thrust_coefficients
from comshift.params.schema import PlatformParams
from comshift.sim.contact import Wall
from comshift.sim.mujoco_model import build_mjcf
from comshift.sim.state import InitialState, TrueState

F64 = NDArray[np.float64]


#: Name of the contact sensor added to the compiled model when there is a wall.
CONTACT_SENSOR = "tip_wall_force"


def with_contact_sensor(xml: str) -> str:
    """The MJCF with a sensor of the wall's net contact force on the tip (in W), appended.

    Args:
        xml: MJCF from :func:`comshift.sim.mujoco_model.build_mjcf` with a wall.

    Returns:
        The MJCF text with ``<contact name="tip_wall_force" .../>`` after the other sensors.
    """
    sensor = (f'<contact name="{CONTACT_SENSOR}" geom1="wall" geom2="tip" data="force" '
              'reduce="netforce" num="1"/>')
    if "</sensor>" in xml:
        return xml.replace("</sensor>", f"  {sensor}\n  </sensor>", 1)
    return xml.replace("</mujoco>", f"  <sensor>{sensor}</sensor>\n</mujoco>", 1)


class MujocoError(RuntimeError):
    """MuJoCo raised a warning (instability, solver failure); the run must stop."""


class MujocoPlant:
    """The platform in MuJoCo with the same ``step``/``state`` interface as the reference plant.

    Args:
        params: the plant's own parameter copy.
        dt: physics step [s] (MuJoCo's timestep).
        init: initial state.
        wall: the wall, or None for free flight.
        friction: tip-wall friction; None = ``params.contact.friction``.
    """

    engine = "mujoco"

    def __init__(
        self,
        params: PlatformParams,
        dt: float,
        init: InitialState,
        wall: Wall | None = None,
        friction: float | None = None,
    ) -> None:
        self.params = params
        self.dt = dt
        self.xml = build_mjcf(params, wall=wall, timestep_s=dt, p_WB0=init.p_WB, friction=friction)
        self.model = None
        if wall is not None:
            try:
                self.model = mujoco.MjModel.from_xml_string(with_contact_sensor(self.xml))
            except ValueError:  # a MuJoCo without contact sensors: the compiled loop is off
                self.model = None
        self.has_contact_sensor = self.model is not None
        if self.model is None:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        self.k_t = thrust_coefficients(params)
        self._t_max = self.k_t * params.rotor.omega_max_rad_s**2
        self._tilt_lo, self._tilt_hi = params.tilt_range_rad
        self._tilt_step = params.tilt.rate_limit_rad_s * dt
        self._plate_hi = float(m.jnt_range[m.joint("plate").id][1])
        self._plate_speed = params.plate.speed_m_s
        self._q_tilt = m.jnt_qposadr[m.joint("tilt").id]
        self._q_plate = m.jnt_qposadr[m.joint("plate").id]
        self._v_tilt = m.jnt_dofadr[m.joint("tilt").id]
        self._tip_geom = m.geom("tip").id
        self._wall_geom = m.geom("wall").id if wall is not None else -1
        self._n_W = wall.n_W if wall is not None else np.zeros(3)
        self._force6 = np.zeros(6)
        self._thrust = np.zeros(8)
        # initial state
        d.qpos[0:3] = init.p_WB
        d.qpos[3:7] = np.asarray(init.q_WB) / np.linalg.norm(init.q_WB)
        d.qvel[0:3] = init.v_WB_W
        d.qvel[3:6] = init.w_WB_B  # free joint: angular velocity in the body frame
        d.qpos[self._q_tilt] = init.tilt_rad
        d.qpos[self._q_plate] = init.plate_l_m
        omega0 = np.zeros(8) if init.omega is None else np.asarray(init.omega, dtype=float)
        thrust0 = np.minimum(self.k_t * omega0**2, self._t_max)
        d.act[0:8] = thrust0
        d.ctrl[0:8] = thrust0
        d.act[8] = init.tilt_rad
        d.ctrl[8] = init.tilt_rad
        d.ctrl[9] = init.plate_l_m
        self._tilt_cmd = init.tilt_rad
        self._plate_cmd = init.plate_l_m
        mujoco.mj_forward(m, d)
        self.state = TrueState()
        self._update_state()

    def step(
        self,
        omega_cmd: F64,
        tilt_cmd: float,
        plate_cmd: float,
        plate_speed_m_s: float | None = None,
    ) -> TrueState:
        """Advance one MuJoCo step under the commands (same signature as the reference plant).

        Raises:
            MujocoError: if MuJoCo reports a warning (the state is kept as it was reached).
        """
        d, dt = self.data, self.dt
        np.multiply(self.k_t, omega_cmd * omega_cmd, out=self._thrust)
        np.minimum(self._thrust, self._t_max, out=self._thrust)
        d.ctrl[0:8] = self._thrust
        target = min(max(tilt_cmd, self._tilt_lo), self._tilt_hi)
        step = min(max(target - self._tilt_cmd, -self._tilt_step), self._tilt_step)
        self._tilt_cmd += step
        d.ctrl[8] = self._tilt_cmd
        speed = self._plate_speed if plate_speed_m_s is None else plate_speed_m_s
        target = min(max(plate_cmd, 0.0), self._plate_hi)
        self._plate_cmd += min(max(target - self._plate_cmd, -speed * dt), speed * dt)
        d.ctrl[9] = self._plate_cmd
        n_warn = int(d.warning.number.sum())
        mujoco.mj_step(self.model, d)
        if int(d.warning.number.sum()) > n_warn:
            self._update_state()
            raise MujocoError(self._warning_text())
        self._update_state()
        return self.state

    def _warning_text(self) -> str:
        hits = []
        for i, w in enumerate(self.data.warning):
            if w.number > 0:
                try:
                    hits.append(mujoco.mjtWarning(i).name)
                except (ValueError, TypeError):
                    hits.append(f"warning {i}")
        return "MuJoCo warning: " + ", ".join(hits)

    def contact_force_W(self) -> F64:
        """Total force (3,) of the wall on the tip, in W [N]."""
        m, d = self.model, self.data
        f = np.zeros(3)
        for i in range(d.ncon):
            c = d.contact[i]
            pair = (c.geom1, c.geom2)
            if self._tip_geom not in pair or self._wall_geom not in pair:
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            frame = c.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2 in W
            f_W = frame.T @ self._force6[:3]  # force of geom1 on geom2, in W
            f += f_W if c.geom2 == self._tip_geom else -f_W
        return f

    def _update_state(self) -> None:
        d, s = self.data, self.state
        q = d.qpos
        R = quat_to_R(q[3:7])
        s.t = float(d.time)
        s.p_WB[:] = q[0:3]
        s.R_WB[:] = R
        s.v_WB_W[:] = d.qvel[0:3]
        s.w_WB_B[:] = d.qvel[3:6]
        thrust = np.maximum(d.act[0:8], 0.0)
        s.omega[:] = np.sqrt(thrust / self.k_t)
        s.tilt_rad = float(q[self._q_tilt])
        s.plate_l_m = float(q[self._q_plate])
        f = self.contact_force_W() if self._wall_geom >= 0 else np.zeros(3)
        s.f_C_W[:] = f
        f_n = float(f @ self._n_W)
        s.f_n_N = max(f_n, 0.0) if math.isfinite(f_n) else f_n
        s.in_contact = s.f_n_N > 0.0
