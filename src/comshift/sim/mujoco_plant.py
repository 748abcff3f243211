"""MuJoCo plant: the generated MJCF model stepped by MuJoCo, behind the reference plant's interface.

Commands arrive as rotor speeds, tilt and plate position, as for the reference plant: rotor speed
commands become thrust controls k_t,i Omega^2 (MuJoCo filters them with the motor time constant),
the tilt command is rate-limited here before MuJoCo's servo, and the plate command is rate-limited
here (the lead screw's speed) before MuJoCo's stiff lead-screw actuator (:func:`mj_controls`).
The true state is read back by :func:`mj_truth`; the contact force from a MuJoCo contact sensor
``tip_wall_force`` (the net force of the wall on the tip, in W) that the compiled model carries
beyond the exported MJCF (:attr:`MujocoPlant.xml`). Sensors do not act on the dynamics;
:meth:`MujocoPlant.contact_force_W` walks MuJoCo's contact list instead, and tests hold the two
equal.

:func:`mj_controls` and :func:`mj_truth` are hot code (:mod:`comshift.jit`) over the rows
:data:`MJ_CONFIG` and :data:`MJ_STATE`: :meth:`MujocoPlant.step` and the compiled closed loop
(:mod:`comshift.sim.mujoco_loop`) call the same two functions.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from comshift.jit import ijit
from comshift.model.aero import AERO_CONFIG, aero_config, thrust_ceiling
from comshift.model.rotations import quat_to_R_into
from comshift.model.wrench import thrust_coefficients
from comshift.params.schema import PlatformParams
from comshift.rows import Field, row
from comshift.sim.contact import Wall, contact_points
from comshift.sim.mujoco_model import build_mjcf, tip_names
from comshift.sim.state import TRUTH, InitialState, TrueState

F64 = NDArray[np.float64]


#: Name of the contact sensor added to the compiled model when there is a wall.
CONTACT_SENSOR = "tip_wall_force"

MJ_CONFIG = row(
    "MuJoCo plant configuration",
    Field("k_t", 8, "N/(rad/s)^2", "", "thrust coefficient of each rotor (lower rotors: eta k_t)"),
    Field("thrust_max", 8, "N", "", "thrust limit of each rotor"),
    Field("tilt_lo", 1, "rad", "B", "lower tilt limit"),
    Field("tilt_hi", 1, "rad", "B", "upper tilt limit"),
    Field("tilt_step", 1, "rad", "", "tilt rate limit times dt"),
    Field("plate_hi", 1, "m", "B", "plate travel end"),
    Field("plate_speed", 1, "m/s", "", "lead-screw speed (the platform's)"),
    Field("dt", 1, "s", "", "physics step (MuJoCo's timestep)"),
    Field("q_tilt", 1, "index", "", "qpos address of the tilt hinge"),
    Field("q_plate", 1, "index", "", "qpos address of the plate slide"),
    Field("sensor", 1, "index", "", "sensordata address of the tip-wall force, -1 without a wall"),
    Field("n_W", 3, "-", "W", "wall outward normal"),
    Field("aero", AERO_CONFIG.size, "", "", "rotor aerodynamics, an AERO_CONFIG row "
          "(comshift.model.aero)"),
)
MJ_STATE = row(
    "MuJoCo actuator ramps",
    Field("tilt_cmd", 1, "rad", "B", "rate-limited tilt command sent to the servo"),
    Field("plate_cmd", 1, "m", "B", "rate-limited plate command sent to the lead screw"),
)
_M, _MS, _T = MJ_CONFIG.ix, MJ_STATE.ix, TRUTH.ix


@ijit
def mj_controls(mc: np.ndarray, ms: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
                plate_cmd: float, has_speed: bool, speed: float, tr: np.ndarray,
                ctrl: np.ndarray) -> None:
    """MuJoCo's controls for one physics step into ``ctrl`` (10,); the ramps in ``ms`` advance.

    Args:
        mc: (MJ_CONFIG.size,) configuration.
        ms: (MJ_STATE.size,) actuator ramps, advanced by one step.
        omega_cmd: (8,) rotor speed commands [rad/s]: thrust min(k_t,i Omega^2, s(t)
            thrust_max_i) with the battery-sag ceiling s(t) of :mod:`comshift.model.aero` at
            the true state's time.
        tilt_cmd: tilt command [rad]: clamped to the range, rate-limited.
        plate_cmd: plate command [m]: clamped to the travel, rate-limited at the screw speed.
        has_speed: a plate speed is given for this step (else the platform's).
        speed: that speed [m/s].
        tr: (TRUTH.size,) the true state at the step's start.
        ctrl: (10,) written: 8 thrusts [N], the servo's tilt [rad], the screw's position [m].
    """
    s = thrust_ceiling(mc, _M.aero, tr[_T.t])
    for i in range(8):
        th = mc[_M.k_t + i] * (omega_cmd[i] * omega_cmd[i])
        tmax = mc[_M.thrust_max + i] * s
        th = tmax if tmax < th else th  # NaN propagating
        ctrl[i] = th
    lo, hi = mc[_M.tilt_lo], mc[_M.tilt_hi]
    target = lo if lo > tilt_cmd else tilt_cmd
    target = hi if hi < target else target
    ts = mc[_M.tilt_step]
    step = target - ms[_MS.tilt_cmd]
    step = -ts if -ts > step else step
    step = ts if ts < step else step
    ms[_MS.tilt_cmd] += step
    ctrl[8] = ms[_MS.tilt_cmd]
    v = speed if has_speed else mc[_M.plate_speed]
    phi = mc[_M.plate_hi]
    target = 0.0 if 0.0 > plate_cmd else plate_cmd
    target = phi if phi < target else target
    ms_ = v * mc[_M.dt]
    d = target - ms[_MS.plate_cmd]
    d = -ms_ if -ms_ > d else d
    d = ms_ if ms_ < d else d
    ms[_MS.plate_cmd] += d
    ctrl[9] = ms[_MS.plate_cmd]


@ijit
def mj_truth(mc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray,
             sensordata: np.ndarray, t: float, tr: np.ndarray) -> None:
    """The true state (TRUTH row ``tr``) of MuJoCo's state at time ``t`` [s].

    Rotor speeds follow from the filtered thrusts (MuJoCo's actuator activations), Omega =
    sqrt(max(act, 0) / k_t);
    the push force is the contact sensor's force along the wall normal.
    """
    quat_to_R_into(qpos[3], qpos[4], qpos[5], qpos[6], tr[_T.R_WB:_T.R_WB + 9])
    tr[_T.t] = t
    for i in range(3):
        tr[_T.p_WB + i] = qpos[i]
        tr[_T.v_WB_W + i] = qvel[i]
        tr[_T.w_WB_B + i] = qvel[3 + i]  # free joint: angular velocity in the body frame
    for i in range(8):
        a = act[i]
        a = 0.0 if 0.0 > a else a  # NaN propagating
        tr[_T.omega + i] = math.sqrt(a / mc[_M.k_t + i])
    tr[_T.thrust_ceiling] = thrust_ceiling(mc, _M.aero, t)
    tr[_T.tilt] = qpos[int(mc[_M.q_tilt])]
    tr[_T.plate_l] = qpos[int(mc[_M.q_plate])]
    k = int(mc[_M.sensor])
    f_n = 0.0
    for i in range(3):
        f = sensordata[k + i] if k >= 0 else 0.0
        tr[_T.f_C_W + i] = f
        f_n += f * mc[_M.n_W + i]
    if math.isfinite(f_n):
        f_n = 0.0 if 0.0 > f_n else f_n
    tr[_T.f_n] = f_n
    tr[_T.in_contact] = 1.0 if f_n > 0.0 else 0.0


def mujoco_config(plant: MujocoPlant) -> np.ndarray:
    """The configuration row (:data:`MJ_CONFIG`) of a MuJoCo plant's model and parameters."""
    return plant.config.copy()


def with_contact_sensor(xml: str) -> str:
    """The MJCF with a sensor of the wall's net contact force on the tip (in W), appended.

    Args:
        xml: MJCF from :func:`comshift.sim.mujoco_model.build_mjcf` with a wall.

    Returns:
        The MJCF text with ``<contact name="tip_wall_force" .../>`` after the other sensors
        (the wall against the tip geom, or against every carrier of a contact patch).
    """
    other = 'subtree2="patch"' if '<body name="patch"' in xml else 'geom2="tip"'
    sensor = (f'<contact name="{CONTACT_SENSOR}" geom1="wall" {other} data="force" '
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
        xml = with_contact_sensor(self.xml) if wall is not None else self.xml
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        k_t = thrust_coefficients(params)
        q_tilt = int(m.jnt_qposadr[m.joint("tilt").id])
        q_plate = int(m.jnt_qposadr[m.joint("plate").id])
        self._tip_geoms = {m.geom(n).id for n in tip_names(len(contact_points(params)))}
        self._wall_geom = m.geom("wall").id if wall is not None else -1
        lo, hi = params.tilt_range_rad
        #: (MJ_CONFIG.size,) the configuration row.
        self.config = MJ_CONFIG.zeros()
        MJ_CONFIG.pack(
            self.config, k_t=k_t, thrust_max=k_t * params.rotor.omega_max_rad_s**2, tilt_lo=lo,
            tilt_hi=hi, tilt_step=params.tilt.rate_limit_rad_s * dt,
            plate_hi=float(m.jnt_range[m.joint("plate").id][1]),
            plate_speed=params.plate.speed_m_s, dt=dt, q_tilt=q_tilt, q_plate=q_plate,
            sensor=m.sensor_adr[m.sensor(CONTACT_SENSOR).id] if wall is not None else -1,
            n_W=wall.n_W if wall is not None else np.zeros(3),
            aero=aero_config(params))
        #: (MJ_STATE.size,) the actuator ramps (rate-limited tilt and plate commands).
        self.actuator_row = MJ_STATE.zeros()
        self._ctrl = np.zeros(m.nu)
        # initial state
        d.qpos[0:3] = init.p_WB
        d.qpos[3:7] = np.asarray(init.q_WB) / np.linalg.norm(init.q_WB)
        d.qvel[0:3] = init.v_WB_W
        d.qvel[3:6] = init.w_WB_B  # free joint: angular velocity in the body frame
        d.qpos[q_tilt] = init.tilt_rad
        d.qpos[q_plate] = init.plate_l_m
        omega0 = np.zeros(8) if init.omega is None else np.asarray(init.omega, dtype=float)
        thrust0 = np.minimum(k_t * omega0**2, self.config[MJ_CONFIG.slice("thrust_max")])
        d.act[0:8] = thrust0
        d.ctrl[0:8] = thrust0
        d.act[8] = init.tilt_rad
        d.ctrl[8] = init.tilt_rad
        d.ctrl[9] = init.plate_l_m
        self.actuator_row[:] = (init.tilt_rad, init.plate_l_m)
        mujoco.mj_forward(m, d)
        self.state = TrueState()
        self._read_state()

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
        d = self.data
        speed = 0.0 if plate_speed_m_s is None else float(plate_speed_m_s)
        mj_controls(self.config, self.actuator_row, np.asarray(omega_cmd, dtype=float),
                    float(tilt_cmd), float(plate_cmd), plate_speed_m_s is not None, speed,
                    self.state.row, self._ctrl)
        d.ctrl[:10] = self._ctrl[:10]
        n_warn = int(d.warning.number.sum())
        mujoco.mj_step(self.model, d)
        self._read_state()
        if int(d.warning.number.sum()) > n_warn:
            raise MujocoError(self.warning_text())
        return self.state

    def warning_text(self) -> str:
        """The MuJoCo warnings raised so far, by name."""
        hits = []
        for i, w in enumerate(self.data.warning):
            if w.number > 0:
                try:
                    hits.append(mujoco.mjtWarning(i).name)
                except (ValueError, TypeError):
                    hits.append(f"warning {i}")
        return "MuJoCo warning: " + ", ".join(hits)

    def contact_force_W(self) -> F64:
        """Total force (3,) of the wall on the tip (all carriers of a patch), in W [N]."""
        m, d = self.model, self.data
        f = np.zeros(3)
        force6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            pair = (c.geom1, c.geom2)
            if self._wall_geom not in pair or not self._tip_geoms & set(pair):
                continue
            mujoco.mj_contactForce(m, d, i, force6)
            frame = c.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2 in W
            f_W = frame.T @ force6[:3]  # force of geom1 on geom2, in W
            f += f_W if c.geom2 in self._tip_geoms else -f_W
        return f

    def _read_state(self) -> None:
        d = self.data
        mj_truth(self.config, d.qpos, d.qvel, d.act, d.sensordata, float(d.time), self.state.row)
