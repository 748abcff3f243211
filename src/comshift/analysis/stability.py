"""The closed loop linearised about a steady push: eigenvalues, modes and critical forces.

Nothing is re-derived here. The map that is linearised is the compiled closed loop itself
(:func:`comshift.sim.loop.reference_vehicle`): the set point, the sensors
(:mod:`comshift.sim.sensors`: sampling, latency, the mocap velocity filter), the control law
(:func:`comshift.control.law.ctrl_step`, with its force-projection switch), the reference plant
(:func:`comshift.sim.reference.plant_step`: motor lag, servo lag, foam and friction at the tip)
and the integrators, or the same loop on MuJoCo (:func:`comshift.sim.mujoco_loop.mujoco_vehicle`:
its rigid bodies, actuator filters and soft contact, whose friction holds the tip; the state then
includes ``MjData``'s qpos, qvel and act, copied whole, warm start included, for every
evaluation). Sensor noise is zero.

1. The push: a scenario with one INTERACTION phase holding the depth dp that gives the requested
   normal force in statics, f = K_x (dp - f / k), with the tip on a wall at yaw 0; the vehicle
   starts at that equilibrium guess with its rotors and tilt at the controller's command.
2. The state z of the loop: the reference plant's state (position, attitude as a rotation vector
   about the equilibrium attitude, body velocities, rotor speeds, tilt and any state the plant
   adds; not the plate, whose rate-limited lead screw holds its position), the attitude integral
   e_I, and the sensors' state (the velocity filter, the last mocap sample, every delivered value
   and every sample still in flight, oldest first).
3. The map Phi: z -> z after one period of the sensor schedule, T = the least common multiple of
   the control and sensor periods (0.1 s for 250 Hz control and 120 Hz mocap; one control period
   with ideal sensors). The schedule (which samples are in flight) is the same at both ends.
4. The equilibrium z*: the loop settled for 1 s, then Newton on Phi(z) = z.
5. The Jacobian A = dPhi/dz at z* by central differences; its eigenvalues mu give the
   continuous-time exponents s = ln(mu) / T (real parts exact; imaginary parts modulo 2 pi / T).

Mode names (:func:`mode_label`) come from the eigenvector's body motion: the pose part (position
of O_B, rotation times x_T) decides among ``x``, ``y``, ``z``, ``roll``, ``pitch``, ``yaw``; a slow
lateral mode (|s| below :data:`CREEP_RATE` and the tip sliding along the wall more than the body
turns) is ``creep``; a mode faster than the control rate's Nyquist frequency (its velocities over
its displacements) is ``fast``, and an unstable fast mode is the reference plant's explicit step
failing on the stiff friction damper, not a mode of the vehicle: the push then counts as one the
loop cannot hold (:class:`LoopStoppedError`, critical force ``stopped``). The critical force of a
mode is where its largest growth rate crosses zero (bisection in the push force).

The closed forms the tests hold this against (no friction, force projected with the measured
angles, the wall force fixed in W): the tip's normal force f at x_T ahead of O_B gives a
destabilising stiffness f x_T in yaw and in pitch, against K_R + K_I (the integral of e_w gives K_I
e_R); the integral's c2 part lowers the threshold by I K_I c2 / K_w (Routh on I s^3 + K_w s^2 +
(K_R + K_I - f x_T) s + K_I c2). With the tip pinned (MuJoCo) the body turns about the tip and
the impedance adds K_y x_T^2: yaw buckles near (K_R,z + K_I,z + K_y x_T^2) / x_T with the measured
angles, while with the desired angles the rotor force turns with the body and cancels f x_T: no
force threshold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comshift.control import law
from comshift.errors import ComshiftInputError
from comshift.model.push import set_point_depth_m
from comshift.params import PlatformParams, with_overrides
from comshift.scenarios.schema import InitialSpec, PhaseSpec, Scenario, WallSpec
from comshift.sim import loop as lp
from comshift.sim import sensors as sn
from comshift.sim.reference import BODY, PLANT_STATE, plant_truth
from comshift.sim.state import TRUTH

F64 = NDArray[np.float64]

#: Wall position along x_W of the analysed push [m] (the result does not depend on it).
WALL_X_M = 1.0
#: Height of O_B during the push [m].
HEIGHT_M = 1.0
#: Settling time before the Newton iteration [s].
SETTLE_S = 0.5
#: Growth rate below which a lateral slow mode counts as creep [1/s] (|s| bound).
CREEP_RATE = 1.0
#: Mode names, in the order of tables and plots (``internal``: no motion of the body, such as
#: the roll integral when K_I,x = 0; never counted as a mode of the push).
MODES = ("x", "y", "z", "roll", "pitch", "yaw", "creep")
INTERNAL = "internal"
#: Ratio |velocity| / |displacement| of an eigenvector above which its mode is ``fast``: faster
#: than the control rate's Nyquist frequency (contact and actuator modes); an unstable one is no
#: closed-loop mode but the reference plant's explicit step failing on a stiff term (its friction
#: damper mu f_n / v_eps on the light tip) [-, times pi x control rate].
INTEGRATION_NYQUIST = 1.0
#: Name of such a mode (stable ones are listed, never counted as modes of the push).
FAST = "fast"
#: Pseudo-mode of a push the loop cannot hold at all (:class:`LoopStoppedError`).
STOPPED = "stopped"
#: Pose content below which an eigenvector is ``internal`` (of its largest component) [-].
POSE_FLOOR = 1e-6
#: Growth rates within this of zero are neutral, not unstable: a stuck anchor makes a family of
#: equilibria (eigenvalue 1 to rounding) [1/s].
GROWTH_TOL = 1e-5
#: Central-difference step of each kind of coordinate [its unit].
FD_STEP = {"rotor": 1e-4, "thrust": 1e-6, "default": 1e-6}
#: Newton iterations at most, and the tolerance on |Phi(z) - z|.
NEWTON_ITERS, NEWTON_TOL = 8, 1e-11
#: Eigenvalue magnitude below which a direction is not a mode (redundant coordinates) [-].
MU_FLOOR = 1e-9

_CH = sn.CHANNEL.ix
_SC = sn.SENSOR_CONFIG.ix
_SS = sn.SENSOR_STATE.ix
_PS = PLANT_STATE.ix
_X = BODY.ix
_T = TRUTH.ix
V, VN, LS = lp.V, lp.VN, lp.LS


class LoopStoppedError(RuntimeError):
    """The analysed push stopped (diverged, flipped) while settling or within one map period.

    On the reference plant this is also how its explicit integration fails when the friction's
    damping mu f_n / v_eps outgrows the 1 kHz step (the light tip): an unstable ``fast`` mode, or
    the run blowing up; a sweep reports the force where it happens as the critical force of
    :data:`STOPPED`.
    """


@dataclass(frozen=True)
class StabilityCase:
    """One steady push to linearise about.

    Attributes:
        push_N: normal force the push depth is set for, in statics [N] (the equilibrium's own
            force is reported as ``f_n_N``).
        friction: wall friction coefficient mu [-]; None = the plant's ``contact.friction``.
        plate_l_m: plate position l (held) [m].
        latency_s: latency added to every sensor channel's ``latency_s`` [s].
        projection: ``"desired"`` or ``"measured"`` angles in the force projection
            (:func:`comshift.control.law.config`).
        sensors: ``"realistic"`` (sampling, latency, filter; no noise) or ``"ideal"``.
        v_eps_m_s: the reference plant's friction regularisation speed [m/s] (its
            ``regularised`` friction model only).
        overrides: parameter overrides of both copies (``{"control.K_R": [5, 5, 3]}``).
        engine: ``"reference"`` (the paper's rigid body, regularised friction) or ``"mujoco"``
            (its rigid bodies and soft contact, which holds the tip).
    """

    push_N: float = 10.0
    friction: float | None = None
    plate_l_m: float = 0.0
    latency_s: float = 0.0
    projection: str = "desired"
    sensors: str = "realistic"
    v_eps_m_s: float = 0.05
    overrides: dict[str, Any] = field(default_factory=dict)
    engine: str = "reference"


@dataclass(frozen=True)
class Linearisation:
    """The loop linearised about one push.

    Attributes:
        case: the push.
        f_n_N: normal force at the equilibrium [N].
        period_s: T, the period of the map [s].
        mu: (n,) eigenvalues of the map's Jacobian (modes with |mu| < MU_FLOOR dropped).
        s: (n,) continuous-time exponents ln(mu) / T [1/s].
        labels: (n,) mode name of each eigenvalue.
        A: (N, N) the Jacobian.
        residual: |Phi(z*) - z*| at the equilibrium.
    """

    case: StabilityCase
    f_n_N: float
    period_s: float
    mu: NDArray[np.complex128]
    s: NDArray[np.complex128]
    labels: tuple[str, ...]
    A: F64
    residual: float

    def growth(self, mode: str | None = None) -> float:
        """Largest growth rate Re(s) [1/s] of the mode named ``mode`` (all modes: None).

        -inf where no eigenvalue carries that name; ``internal`` and ``fast`` directions never
        count.
        """
        r = [float(s.real) for s, lb in zip(self.s, self.labels, strict=True)
             if (mode is None and lb not in (INTERNAL, FAST)) or lb == mode]
        g = max(r) if r else -math.inf
        return 0.0 if abs(g) < GROWTH_TOL else g

    def rows(self) -> list[dict[str, Any]]:
        """One dict per eigenvalue: mode, Re s [1/s], Im s [rad/s], |mu| (slowest decay first)."""
        order = np.argsort(-self.s.real)
        return [{"mode": self.labels[i], "re_s_1_s": float(self.s[i].real),
                 "im_s_rad_s": float(self.s[i].imag), "abs_mu": float(abs(self.mu[i]))}
                for i in order]


# -------------------------------------------------------------------------------------------
# The push as a packed vehicle
# -------------------------------------------------------------------------------------------
def case_params(params: PlatformParams, case: StabilityCase) -> PlatformParams:
    """The parameters of a case: its overrides, and its added latency on every channel."""
    over = dict(case.overrides)
    if case.latency_s:
        for ch in ("mocap", "gyro", "rotor_speed", "tilt_encoder", "plate_encoder"):
            over[f"sensors.{ch}.latency_s"] = getattr(params.sensors, ch).latency_s + case.latency_s
    return with_overrides(params, over) if over else params


def push_depth_m(params: PlatformParams, push_N: float) -> float:
    """The push depth dp [m] whose static normal force is ``push_N``: f = K_x (dp - f / k).

    :func:`comshift.model.push.set_point_depth_m` of the parameters' K_x and foam.
    """
    return set_point_depth_m(push_N, params.control.K_p[0], params.contact.stiffness_n_m)


def push_scenario(params: PlatformParams, case: StabilityCase, duration_s: float) -> Scenario:
    """A scenario holding the case's push from t = 0, started at its static equilibrium guess."""
    dp = push_depth_m(params, case.push_N)
    x_T = params.tip_x_m
    x0 = WALL_X_M - x_T + case.push_N / params.contact.stiffness_n_m
    return Scenario(
        name="stability", sensors=case.sensors,  # type: ignore[arg-type]
        wall=WallSpec(x_m=WALL_X_M, friction=case.friction, friction_v_eps_m_s=case.v_eps_m_s),
        initial=InitialSpec(p_WB_m=(x0, 0.0, HEIGHT_M), plate_l_m=case.plate_l_m, hover=True),
        phases=[PhaseSpec(name="push", duration_s=duration_s, mode="interaction",
                          position_m=(0.0, 0.0, HEIGHT_M), dp_m=dp,
                          plate_target_m=case.plate_l_m)],
    )


#: Largest latency the analysis adds [s]: its linearised state holds every sensor sample in
#: flight (0.1 s at the bundled rates is about 200 samples, 600 coordinates, and a Jacobian of
#: 1200 period maps per push force: hours), and 0.1 s is 25 control periods at 250 Hz.
MAX_ADDED_LATENCY_S = 0.1
#: Most sensor samples in flight (latency x rate, summed over the channels) of a case.
MAX_SAMPLES_IN_FLIGHT = 1000


def _real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_case(params: PlatformParams, case: StabilityCase) -> None:
    """Refuse a case the analysis cannot linearise (one line naming the field and the rule).

    Raises:
        ComshiftInputError: a non-positive or non-finite force, a negative friction, a latency
            outside [0, :data:`MAX_ADDED_LATENCY_S`] or one whose samples in flight pass
            :data:`MAX_SAMPLES_IN_FLIGHT`, a plate outside [0, the controller's limit], an
            unknown projection or sensor suite.
    """
    if not isinstance(params, PlatformParams):
        raise ComshiftInputError(f"stability params: must be PlatformParams "
                                 f"(comshift.load_params), not a {type(params).__name__}")
    if not isinstance(case, StabilityCase):
        raise ComshiftInputError(f"stability case: must be a StabilityCase, not a "
                                 f"{type(case).__name__}")
    checks = [
        ("push force", case.push_N, _real(case.push_N) and 0 < case.push_N <= 1e5,
         "in (0, 1e5] N"),
        ("friction", case.friction, case.friction is None
         or (_real(case.friction) and 0 <= case.friction <= 10), "in [0, 10]"),
        ("latency", case.latency_s, _real(case.latency_s)
         and 0 <= case.latency_s <= MAX_ADDED_LATENCY_S,
         f"in [0, {MAX_ADDED_LATENCY_S:g}] s (the linearised state holds every sensor sample "
         "in flight)"),
        ("v_eps", case.v_eps_m_s, _real(case.v_eps_m_s) and 0 < case.v_eps_m_s <= 10,
         "in (0, 10] m/s"),
        ("plate", case.plate_l_m, _real(case.plate_l_m)
         and 0.0 <= case.plate_l_m <= law.plate_limit_m(params),
         f"in [0, {law.plate_limit_m(params):.4g}] m"),
        ("projection", case.projection, case.projection in law.FORCE_PROJECTIONS,
         " or ".join(law.FORCE_PROJECTIONS)),
        ("sensors", case.sensors, case.sensors in ("realistic", "ideal"), "realistic or ideal"),
        ("engine", case.engine, case.engine in ("reference", "mujoco"), "reference or mujoco"),
    ]
    for name, value, ok, rule in checks:
        if not ok:
            raise ComshiftInputError(f"stability {name} = {value}: must be {rule}")
    if not isinstance(case.overrides, dict):
        raise ComshiftInputError("stability overrides: must be a mapping of parameter keys")
    p = case_params(params, case)
    chans = ("mocap", "gyro", "rotor_speed", "tilt_encoder", "plate_encoder")
    flight = sum(getattr(p.sensors, ch).latency_s * getattr(p.sensors, ch).rate_hz
                 for ch in chans)
    if flight > MAX_SAMPLES_IN_FLIGHT:
        raise ComshiftInputError(
            f"stability: the sensors' latency x rate is {flight:.4g} samples in flight, more than "
            f"{MAX_SAMPLES_IN_FLIGHT} (the linearised state holds each; lower a latency)")


def pack_push(params: PlatformParams, case: StabilityCase, duration_s: float = 7000.0) -> LoopState:
    """The case as a loop state at its equilibrium guess, on the case's engine.

    The rotors and the tilt start at the controller's command at that state (twice: the tilt
    changes the allocation), so the settling transient is small.
    """
    from comshift.sim.run import pack_vehicle
    from comshift.sim.setup import resolve

    check_case(params, case)
    p = case_params(params, case)
    setup = resolve(push_scenario(p, case, duration_s), engine=case.engine)
    setup = replace(setup, plant_params=p, controller_params=p)
    veh = pack_vehicle(setup, record=False)
    cc = veh.part("cc", law.CONFIG.size)
    cc[law.C.force_measured] = 1.0 if case.projection == "measured" else 0.0
    state = LoopState(veh.row, veh.table, veh.plant)
    row = veh.row
    co, cs = row[V.co:V.co + VN.co], row[V.cs:V.cs + VN.cs]
    sc, ss = lp.sensor_rows(row)
    for _ in range(2):
        lp.period_control(row, veh.table)
        state.set_actuators(co[law.O.omega:law.O.omega + 8], float(co[law.O.tilt_cmd]))
        state.refresh_truth()
        row[V.ls:V.ls + VN.ls] = 0.0
        law.reset_state(cs, cc, True, float(row[V.tr + _T.plate_l]))
        ss[:] = sn.sensor_state(sc)
    return state


def _noise() -> F64:
    return np.zeros(200_000)


class LoopState:
    """One closed loop's whole state: the vehicle row and, on MuJoCo, the plant's ``MjData``.

    Args:
        row: the vehicle row (:data:`comshift.sim.loop.VEHICLE` and the sensor rows).
        plans: the phase table.
        plant: the :class:`~comshift.sim.mujoco_plant.MujocoPlant` (None: reference plant).
    """

    def __init__(self, row: F64, plans: F64, plant: Any = None) -> None:
        self.row = row
        self.plans = plans
        self.plant = plant
        self.noise = _noise()
        self._log = np.zeros((1, lp.LOG.size))
        if plant is not None:
            m = plant.model
            self.q_tilt = int(m.jnt_qposadr[m.joint("tilt").id])
            self.q_plate = int(m.jnt_qposadr[m.joint("plate").id])

    @property
    def engine(self) -> str:
        """``"reference"`` or ``"mujoco"``."""
        return "reference" if self.plant is None else "mujoco"

    def copy(self) -> LoopState:
        """An independent copy (the MuJoCo data copied whole, warm start included)."""
        out = LoopState.__new__(LoopState)
        out.__dict__.update(self.__dict__)
        out.row = self.row.copy()
        out._log = np.zeros((1, lp.LOG.size))
        if self.plant is not None:
            import copy

            import mujoco

            plant = copy.copy(self.plant)
            plant.data = mujoco.MjData(self.plant.model)
            mujoco.mj_copyData(plant.data, self.plant.model, self.plant.data)
            out.plant = plant
        return out

    def assign(self, other: LoopState) -> None:
        """Make this state equal to ``other`` (same engine and sizes), in place."""
        self.row[:] = other.row
        if self.plant is not None:
            import mujoco

            mujoco.mj_copyData(self.plant.data, self.plant.model, other.plant.data)

    @property
    def quat(self) -> F64:
        """View of the attitude quaternion (w, x, y, z) of B in W."""
        if self.plant is None:
            q0 = V.ps + _PS.x + _X.q_WB
            return self.row[q0:q0 + 4]
        return self.plant.data.qpos[3:7]

    def plant_values(self) -> F64:
        """The plant's continuous state but the attitude (see :class:`Coordinates`)."""
        if self.plant is None:
            return self.row[_reference_slots()]
        d = self.plant.data
        keep = [i for i in range(len(d.qpos)) if not 3 <= i < 7]
        return np.concatenate([d.qpos[keep], d.qvel, d.act,
                               [self.row[V.ms + lp.MJ_STATE.ix.tilt_cmd]]])

    def set_plant_values(self, z: F64) -> None:
        """Inverse of :meth:`plant_values`."""
        if self.plant is None:
            self.row[_reference_slots()] = z
            return
        d = self.plant.data
        keep = [i for i in range(len(d.qpos)) if not 3 <= i < 7]
        n1, n2, n3 = len(keep), len(d.qvel), len(d.act)
        d.qpos[keep] = z[:n1]
        d.qvel[:] = z[n1:n1 + n2]
        d.act[:] = z[n1 + n2:n1 + n2 + n3]
        self.row[V.ms + lp.MJ_STATE.ix.tilt_cmd] = z[n1 + n2 + n3]

    def plant_names(self) -> list[str]:
        """Names of :meth:`plant_values`, ``p_WB[i]`` for the body position."""
        if self.plant is None:
            return _reference_names()
        d = self.plant.data
        names = [f"p_WB[{i}]" for i in range(3)]
        names += [f"qpos[{i}]" for i in range(7, len(d.qpos))]
        return names + [f"qvel[{i}]" for i in range(len(d.qvel))] + [
            f"act[{i}]" for i in range(len(d.act))] + ["tilt_cmd"]

    def plant_kinds(self) -> list[str]:
        """Kind of each plant value, for the difference step (rotor speeds and thrusts)."""
        if self.plant is None:
            return [("rotor" if n.startswith("omega") else "default") for n in _reference_names()]
        return [("thrust" if n.startswith("act[") and int(n[4:-1]) < 8 else "default")
                for n in self.plant_names()]

    def set_actuators(self, omega: F64, tilt: float) -> None:
        """Rotors at speed ``omega`` (8,) [rad/s] and the tilt at ``tilt`` [rad], settled."""
        if self.plant is None:
            ps = self.row[V.ps:V.ps + VN.ps]
            ps[_PS.omega:_PS.omega + 8] = omega
            ps[_PS.tilt] = tilt
            return
        d, mc = self.plant.data, self.row[V.mc:V.mc + VN.mc]
        k_t = mc[lp.MJ_CONFIG.slice("k_t")]
        d.act[0:8] = k_t * np.asarray(omega) ** 2
        d.act[8] = tilt
        d.qpos[self.q_tilt] = tilt
        self.row[V.ms + lp.MJ_STATE.ix.tilt_cmd] = tilt

    def refresh_truth(self) -> None:
        """Rewrite the TRUTH row from the plant's state (after the state was displaced)."""
        tr = self.row[V.tr:V.tr + VN.tr]
        if self.plant is None:
            plant_truth(self.row[V.pc:V.pc + VN.pc], self.row[V.ps:V.ps + VN.ps], tr, True,
                        self.row[V.pw:V.pw + VN.pw])
            return
        import mujoco

        from comshift.sim.mujoco_plant import mj_truth

        m, d = self.plant.model, self.plant.data
        mujoco.mj_forward(m, d)
        mj_truth(self.row[V.mc:V.mc + VN.mc], d.qpos, d.qvel, d.act, d.sensordata,
                 float(tr[_T.t]), tr)

    @property
    def stopped(self) -> bool:
        """The loop stopped (diverged, flipped, non-finite, a MuJoCo warning)."""
        return bool(self.row[V.ls + LS.done] != 0.0)

    @property
    def k(self) -> int:
        """The next control step."""
        return int(self.row[V.ls + LS.k])

    def advance(self, k_end: int) -> None:
        """Run the loop to control step ``k_end`` with zero sensor noise, in place."""
        ss = self.row[lp.V_SS:]
        while True:
            if self.plant is None:
                st = lp.reference_vehicle(self.row, self.plans, self.noise, self._log, k_end)
            else:
                from comshift.sim.mujoco_loop import mujoco_vehicle

                m, d = self.plant.model, self.plant.data
                st = mujoco_vehicle(self.row, self.plans, self.noise, self._log, k_end, d.qpos,
                                    d.qvel, d.act, d.ctrl, d.sensordata, d.warning.number,
                                    m._address, d._address)
            if st == lp.ST_OK or st == lp.ST_WARNING:
                return
            if st == lp.ST_NEED_NOISE:
                sn.reset_noise_cursor(ss)
            else:
                raise LoopStoppedError("the analysed push needs the bounded allocator (rotors "
                                       "saturated)")


#: Reference-plant state fields that are no continuous state: time, the plate (held by its
#: self-locking screw) and the stick flags of the contact points (discrete).
_NOT_STATE = ("t", "plate_l", "stuck")


def _reference_slots() -> NDArray[np.int64]:
    """Vehicle-row slots of the reference plant's state but the attitude and :data:`_NOT_STATE`."""
    out = []
    for f in PLANT_STATE.fields:
        off = V.ps + PLANT_STATE.offset(f.name)
        if f.name in _NOT_STATE:
            continue
        if f.name == "x":
            out += [off + BODY.offset(sub.name) + i for sub in BODY.fields
                    if sub.name != "q_WB" for i in range(sub.size)]
        else:
            out += [off + i for i in range(f.size)]
    return np.array(out, dtype=np.int64)


def _reference_names() -> list[str]:
    out = []
    for f in PLANT_STATE.fields:
        if f.name in _NOT_STATE:
            continue
        if f.name == "x":
            out += [f"{sub.name}[{i}]" for sub in BODY.fields if sub.name != "q_WB"
                    for i in range(sub.size)]
        else:
            out += [f"{f.name}[{i}]" for i in range(f.size)]
    return out


def map_period(row: F64) -> tuple[float, int]:
    """(T [s], control steps in T): the least common multiple of the control and sensor periods.

    Raises:
        ComshiftInputError: rates whose periods have no common multiple below 10 s.
    """
    rate = float(row[V.lc + lp.LC.rate])
    dt = Fraction(1.0 / rate).limit_denominator(10**6)
    sc, _ = lp.sensor_rows(row)
    T = dt
    if sc[_SC.ideal] == 0.0:
        for ch in range(5):
            p = Fraction(float(sc[_SC.period + ch])).limit_denominator(10**6)
            T = _lcm(T, p)
    if T > 10:
        raise ComshiftInputError("stability: the control and sensor rates have no common period "
                                 "below 10 s; choose commensurate rates")
    return float(T), round(T / dt)


def _lcm(a: Fraction, b: Fraction) -> Fraction:
    """Least common multiple of two positive rationals."""
    num = math.lcm(a.numerator * b.denominator, b.numerator * a.denominator)
    return Fraction(num, a.denominator * b.denominator)


# -------------------------------------------------------------------------------------------
# The loop's state as coordinates
# -------------------------------------------------------------------------------------------
def sensor_slots(row: F64) -> list[int]:
    """Vehicle-row slots of the sensor values in flight or delivered, oldest first."""
    sc, ss = lp.sensor_rows(row)
    if sc[_SC.ideal] != 0.0:
        return []
    base = lp.V_SS
    out = [base + _SS.v_WB_W + i for i in range(3)]
    out += [base + _SS.prev_p + i for i in range(3)]
    nv = _CH.SIZE
    for ch, n in enumerate(sn.CH_DIMS):
        b = int(sc[_SC.base + ch])
        cap = int(sc[_SC.capacity + ch])
        out += [base + b + nv + i for i in range(n)]
        head, count = int(ss[b + _CH.head]), int(ss[b + _CH.count])
        for j in range(count):
            e = b + nv + n + ((head + j) % cap) * (1 + n)
            out += [base + e + 1 + i for i in range(n)]
    return out


class Coordinates:
    """The loop's continuous state as a vector z about a reference state.

    z = [rotation vector of the attitude about the reference (3), the plant's other continuous
    state (:meth:`LoopState.plant_values`: position, velocities, rotor speeds or thrusts, tilt,
    and on MuJoCo the hinge and slide joints), the attitude integral e_I (3), the sensor values
    (oldest first)]. Two states with the same sensor schedule (the ends of one map period) give
    comparable vectors.

    Args:
        ref: the reference state (z = 0).
    """

    def __init__(self, ref: LoopState) -> None:
        self.ref = ref.copy()
        self.q0 = ref.quat.copy()
        self.plant0 = ref.plant_values().copy()
        self.ctrl_slots = np.array([V.cs + law.S.e_I + i for i in range(3)], dtype=np.int64)
        self.sensor_slots = sensor_slots(ref.row)
        self.names = (["rot[0]", "rot[1]", "rot[2]"] + ref.plant_names()
                      + [f"e_I[{i}]" for i in range(3)]
                      + [f"sensor[{i}]" for i in range(len(self.sensor_slots))])
        self.kinds = (["default"] * 3 + ref.plant_kinds() + ["default"] * 3
                      + ["default"] * len(self.sensor_slots))
        self.n = len(self.names)
        self.i_rot = [0, 1, 2]
        self.i_p = [self.names.index(f"p_WB[{i}]") for i in range(3)]
        # body velocities: linear (3) then angular (3), in B (reference) or as MuJoCo's qvel
        vel = ([f"v_WB_B[{i}]" for i in range(3)] + [f"w_WB_B[{i}]" for i in range(3)]
               if ref.plant is None else [f"qvel[{i}]" for i in range(6)])
        self.i_v = [self.names.index(n) for n in vel]
        self.nyquist = math.pi * float(ref.row[V.lc + lp.LC.rate])
        self.n_plant = len(self.plant0)

    def steps(self) -> F64:
        """(n,) central-difference step of each coordinate."""
        return np.array([FD_STEP[k] for k in self.kinds])

    def extract(self, st: LoopState) -> F64:
        """The coordinates z (n,) of ``st`` relative to the reference.

        Raises:
            RuntimeError: the state's sensor schedule differs from the reference's.
        """
        slots = sensor_slots(st.row)
        if len(slots) != len(self.sensor_slots):
            raise RuntimeError("the sensor schedule is not periodic over the map period")
        e = _quat_mul(_quat_conj(self.q0), st.quat)
        rot = 2.0 * e[1:] * (1.0 if e[0] >= 0.0 else -1.0)
        r0 = self.ref.row
        return np.concatenate([rot, st.plant_values() - self.plant0,
                               st.row[self.ctrl_slots] - r0[self.ctrl_slots],
                               st.row[slots] - r0[self.sensor_slots]])

    def insert(self, z: F64, out: LoopState) -> None:
        """Make ``out`` the reference state displaced by ``z``."""
        out.assign(self.ref)
        rot = z[:3]
        ang = float(np.linalg.norm(rot))
        dq = (np.concatenate([[math.cos(0.5 * ang)], math.sin(0.5 * ang) * rot / ang])
              if ang > 0.0 else np.array([1.0, 0.0, 0.0, 0.0]))
        out.quat[:] = _quat_mul(self.q0, dq)
        k = 3 + self.n_plant
        out.set_plant_values(self.plant0 + z[3:k])
        out.row[self.ctrl_slots] += z[k:k + 3]
        if self.sensor_slots:
            out.row[self.sensor_slots] += z[k + 3:]


def _quat_mul(a: F64, b: F64) -> F64:
    """Hamilton product of scalar-first quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def _quat_conj(q: F64) -> F64:
    return np.array([q[0], -q[1], -q[2], -q[3]])


# -------------------------------------------------------------------------------------------
# Linearisation
# -------------------------------------------------------------------------------------------
class PeriodMap:
    """Phi: z -> z after T, the compiled loop run from a reference state displaced by z.

    Args:
        ref: the loop at a control-period boundary (the reference, z = 0).
    """

    def __init__(self, ref: LoopState) -> None:
        self.coords = Coordinates(ref)
        self.T, self.n_steps = map_period(ref.row)
        self.k0 = ref.k
        self.buf = ref.copy()

    def __call__(self, z: F64) -> F64:
        """Phi(z) (n,)."""
        self.coords.insert(z, self.buf)
        self.buf.refresh_truth()
        sn.reset_noise_cursor(self.buf.row[lp.V_SS:])
        self.buf.advance(self.k0 + self.n_steps)
        if self.buf.stopped:
            raise LoopStoppedError("the analysed push stopped (diverged, flipped or warned) "
                                   "within one period")
        return self.coords.extract(self.buf)

    def jacobian(self, z: F64) -> F64:
        """dPhi/dz (n, n) at ``z`` by central differences."""
        h = self.coords.steps()
        n = len(z)
        A = np.empty((n, n))
        for i in range(n):
            dz = np.zeros(n)
            dz[i] = h[i]
            A[:, i] = (self(z + dz) - self(z - dz)) / (2.0 * h[i])
        return A

    def rebase(self, z: F64) -> PeriodMap:
        """The same map about the reference displaced by ``z``."""
        st = self.buf.copy()
        self.coords.insert(z, st)
        st.refresh_truth()
        return PeriodMap(st)


def equilibrium(pm: PeriodMap) -> tuple[PeriodMap, F64, float]:
    """The map rebased at its fixed point (Newton), the Jacobian there and the residual."""
    z = np.zeros(pm.coords.n)
    A = pm.jacobian(z)
    for _ in range(NEWTON_ITERS):
        g = pm(z) - z
        if float(np.abs(g).max()) < NEWTON_TOL:
            break
        z = z + np.linalg.lstsq(A - np.eye(len(z)), -g, rcond=1e-12)[0]
    pm2 = pm.rebase(z)
    A = pm2.jacobian(np.zeros(pm2.coords.n))
    res = float(np.abs(pm2(np.zeros(pm2.coords.n))).max())
    return pm2, A, res


def mode_label(v: NDArray[np.complex128], s: complex, coords: Coordinates, x_T: float) -> str:
    """The name of the mode with eigenvector ``v`` and exponent ``s`` (module docstring).

    Pose: the position of O_B (3) [m] and the rotation vector times x_T [m]; the largest of the
    six names the mode (``internal`` where the body does not move), the lateral pair decided by
    the point of x_B that does not move sideways: ``yaw`` when it lies within 2 x_T of O_B (a
    turn about O_B or the tip), ``y`` otherwise (a translation); a lateral oscillation (|Im s|
    above |Re s|) slower than :data:`CREEP_RATE` whose tip moves along the wall more than x_T
    times its yaw is ``creep`` (a slow real root, as the frictionless yaw divergence's second
    one, keeps the name of its motion: issue 24); one whose velocity over displacement exceeds
    the control rate's Nyquist frequency is ``fast`` (:data:`INTEGRATION_NYQUIST`; its own
    velocities give its true frequency, which the map's period aliases).
    """
    p = np.abs(v[coords.i_p])
    r = np.abs(v[coords.i_rot]) * x_T
    pose = np.concatenate([p, r])
    if pose.max() <= POSE_FLOOR * np.abs(v).max():
        return INTERNAL
    vel = np.abs(v[coords.i_v]) * np.array([1.0, 1.0, 1.0, x_T, x_T, x_T])
    if np.linalg.norm(vel) > INTEGRATION_NYQUIST * coords.nyquist * np.linalg.norm(pose):
        return FAST
    name = ("x", "y", "z", "roll", "pitch", "yaw")[int(np.argmax(pose))]
    if name in ("y", "yaw"):
        # the lateral pair by where the body turns: the point of B's x axis that does not
        # move sideways is -p_y / psi from O_B; within 2 x_T of O_B (about O_B, the tip or
        # between) the mode is a turn (yaw), beyond it a sideways translation (y). A
        # pinned-tip yaw has |p_y| = x_T |psi|, where the pose's argmax alone is a coin toss.
        tip_y = abs(v[coords.i_p[1]] + x_T * v[coords.i_rot[2]])
        name = "yaw" if p[1] <= 2.0 * r[2] else "y"
        if abs(s) < CREEP_RATE and abs(s.imag) > abs(s.real) and tip_y > r[2]:
            return "creep"
    return name


def settled(params: PlatformParams, case: StabilityCase) -> LoopState:
    """The case's loop after :data:`SETTLE_S` from its equilibrium guess.

    Raises:
        LoopStoppedError: the loop stopped while settling.
    """
    st = pack_push(params, case)
    rate = float(st.row[V.lc + lp.LC.rate])
    st.advance(round(SETTLE_S * rate))
    if st.stopped:
        raise LoopStoppedError(f"push at {case.push_N} N: the loop stopped while settling")
    return st


def linearise(params: PlatformParams, case: StabilityCase) -> Linearisation:
    """The closed loop of ``case`` linearised about its steady push (module docstring).

    Args:
        params: the platform (both copies: plant and controller).
        case: the push.

    Raises:
        ComshiftInputError: a case :func:`check_case` refuses.
        LoopStoppedError: the loop stops (diverges, saturates) before or during the analysis.
        RuntimeError: the sensor schedule is not periodic.
    """
    pm, A, res = equilibrium(PeriodMap(settled(params, case)))
    mu, vecs = np.linalg.eig(A)
    keep = np.abs(mu) > MU_FLOOR
    mu, vecs = mu[keep], vecs[:, keep]
    s = np.log(mu.astype(complex)) / pm.T
    x_T = params.tip_x_m
    labels = tuple(mode_label(vecs[:, i], complex(s[i]), pm.coords, x_T) for i in range(len(mu)))
    if any(lb == FAST and z.real > 0.0 for lb, z in zip(labels, s, strict=True)):
        raise LoopStoppedError(f"push at {case.push_N} N: a mode faster than the control rate's "
                               "Nyquist frequency grows (the plant's explicit step fails)")
    f_n = float(pm.buf.row[V.tr + _T.f_n])
    return Linearisation(case, f_n, pm.T, mu, s, labels, A, res)


# -------------------------------------------------------------------------------------------
# Critical forces and sweeps
# -------------------------------------------------------------------------------------------
#: Push forces of the default force sweep [N].
DEFAULT_FORCES = tuple(float(f) for f in np.arange(1.0, 40.5, 1.0))
#: Bisection tolerance of a critical force [N].
FORCE_TOL_N = 0.01
#: The parameters a sweep may vary, by name: the case field each sets.
SWEEPS = {"friction": "friction", "plate": "plate_l_m", "latency": "latency_s",
          "v_eps": "v_eps_m_s", "span": "foam.patch_span_m"}
#: Prefix of a sweep over any scalar parameter of both copies (``params.contact.stiffness_n_m``).
PARAM_SWEEP = "params."


def force_sweep(params: PlatformParams, base: StabilityCase,
                forces: tuple[float, ...] = DEFAULT_FORCES) -> list[Linearisation | None]:
    """The loop linearised at each push force of ``forces`` [N] (the rest of ``base`` kept).

    None where the loop stops (:class:`LoopStoppedError`); the forces after it are not tried.
    """
    out: list[Linearisation | None] = []
    for f in forces:
        lin = _try(params, replace(base, push_N=f))
        out.append(lin)
        if lin is None:
            out += [None] * (len(forces) - len(out))
            break
    return out


def _try(params: PlatformParams, case: StabilityCase) -> Linearisation | None:
    try:
        return linearise(params, case)
    except LoopStoppedError:
        return None


def critical_forces(params: PlatformParams, base: StabilityCase,
                    forces: tuple[float, ...] = DEFAULT_FORCES,
                    sweep: list[Linearisation | None] | None = None) -> dict[str, float | None]:
    """The critical push force of every mode: where its growth rate first turns positive [N].

    The first sign change on the grid ``forces`` is refined by bisection to
    :data:`FORCE_TOL_N`. None: the mode is stable on the whole grid (or absent, or the loop
    stopped first); ``-forces[0]``: unstable already at the grid's first force. :data:`STOPPED`
    holds the force where the loop itself stops (None: it never does on the grid).

    Args:
        params: the platform.
        base: the case (its ``push_N`` is replaced).
        forces: increasing grid of push forces [N].
        sweep: :func:`force_sweep` on that grid, when already computed.
    """
    lins = sweep if sweep is not None else force_sweep(params, base, forces)
    n_ok = next((i for i, lin in enumerate(lins) if lin is None), len(lins))
    out: dict[str, float | None] = {}
    for mode in MODES:
        out[mode] = None
        if n_ok == 0:
            continue
        g = [lin.growth(mode) for lin in lins[:n_ok] if lin is not None]
        if g[0] > 0.0:
            out[mode] = -forces[0]
            continue
        for i in range(1, n_ok):
            if g[i] > 0.0 and g[i - 1] <= 0.0:
                out[mode] = _bisect(params, base, mode, forces[i - 1], forces[i])
                break
    out[STOPPED] = None
    if n_ok < len(lins):
        out[STOPPED] = (-forces[0] if n_ok == 0
                        else _bisect(params, base, STOPPED, forces[n_ok - 1], forces[n_ok]))
    return out


def _bisect(params: PlatformParams, base: StabilityCase, mode: str, lo: float,
            hi: float) -> float:
    """The force in [lo, hi] where ``mode``'s growth rate crosses zero (stable at lo) [N].

    :data:`STOPPED` bisects on whether the loop holds the push at all.
    """
    while hi - lo > FORCE_TOL_N:
        mid = 0.5 * (lo + hi)
        lin = _try(params, replace(base, push_N=mid))
        # a stopped loop counts as unstable in every mode (conservative)
        unstable = lin is None or (mode != STOPPED and lin.growth(mode) > 0.0)
        if unstable:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def parameter_sweep(params: PlatformParams, base: StabilityCase, name: str,
                    values: tuple[float, ...],
                    forces: tuple[float, ...] = DEFAULT_FORCES) -> list[dict[str, Any]]:
    """Critical forces of every mode at each value of one parameter of the case.

    Args:
        params: the platform.
        base: the case the others keep.
        name: a key of :data:`SWEEPS` (friction [-], plate [m], latency [s], v_eps [m/s],
            span: the foam patch's side [m]), or ``params.<key>`` for any scalar parameter of
            both copies.
        values: the values.
        forces: the force grid of :func:`critical_forces`.

    Returns:
        One dict per value: ``{"parameter", "value", "critical_N": {mode: N or None}}``.

    Raises:
        ComshiftInputError: an unknown parameter name or a value :func:`check_case` refuses.
    """
    if name not in SWEEPS and not name.startswith(PARAM_SWEEP):
        raise ComshiftInputError(f"stability sweep '{name}': choose one of {', '.join(SWEEPS)}"
                                 f" or a parameter key {PARAM_SWEEP}<key>")
    rows = []
    for v in values:
        case = _sweep_case(params, base, name, float(v))
        rows.append({"parameter": name, "value": float(v),
                     "critical_N": critical_forces(params, case, forces)})
    return rows


def _sweep_case(params: PlatformParams, base: StabilityCase, name: str,
                value: float) -> StabilityCase:
    """The case of one sweep value, checked (ComshiftInputError: one line naming it)."""
    key = SWEEPS.get(name, name[len(PARAM_SWEEP):])
    if "." not in key:
        case = replace(base, **{key: value})
    else:  # a parameter of both copies (the patch span, or any scalar one)
        case = replace(base, overrides={**base.overrides, key: value})
        case_params(params, case)  # an unknown key or a bad value
    check_case(params, case)
    return case


# -------------------------------------------------------------------------------------------
# Simulation: the same push run in closed loop (nonlinear), from a kick
# -------------------------------------------------------------------------------------------
#: Pose coordinates a simulated run can be kicked in and watched by, with their truth slots.
KICKS = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class SimulatedPush:
    """A simulated push after a kick (see :func:`simulate_push`).

    Attributes:
        t: (n,) time since the kick [s].
        deviation: (n,) the watched coordinate's deviation from its value before the kick
            [m or rad].
        stopped: the run stopped (diverged or flipped).
    """

    t: F64
    deviation: F64
    stopped: bool

    def amplification(self) -> float:
        """Largest |deviation| over the last quarter over that over the first quarter [-].

        inf when the run stopped.
        """
        if self.stopped:
            return math.inf
        n = len(self.t)
        q = max(1, n // 4)
        first = float(np.abs(self.deviation[:q]).max())
        last = float(np.abs(self.deviation[-q:]).max())
        return last / first if first > 0.0 else math.inf


def pose_of(tr: F64) -> F64:
    """(6,) x, y, z [m] and roll, pitch, yaw [rad] of a TRUTH row."""
    from comshift.model.rotations import R_to_rpy

    R = tr[_T.R_WB:_T.R_WB + 9]
    return np.concatenate([tr[_T.p_WB:_T.p_WB + 3], R_to_rpy(R)])


def simulate_push(params: PlatformParams, case: StabilityCase, kick: str, size: float,
                  duration_s: float, watch: str | None = None) -> SimulatedPush:
    """The case's push simulated by the closed loop after a kick of one pose coordinate.

    The vehicle settles for :data:`SETTLE_S` from the equilibrium guess, then its true pose is
    displaced by ``size`` in ``kick`` (a rotation about the body axis for roll, pitch, yaw) and
    the run continues for ``duration_s`` with zero sensor noise; the deviation of that
    coordinate from its value before the kick is recorded every control step.

    Args:
        params: the platform.
        case: the push.
        kick: one of :data:`KICKS`.
        size: the kick [m or rad].
        duration_s: simulated time after the kick [s].
        watch: the coordinate recorded (one of :data:`KICKS`); None = the kicked one.
    """
    watch = kick if watch is None else watch
    if kick not in KICKS or watch not in KICKS:
        raise ComshiftInputError(f"stability kick '{kick}', watch '{watch}': choose among "
                                 f"{', '.join(KICKS)}")
    st = settled(params, case)
    row = st.row
    rate = float(row[V.lc + lp.LC.rate])
    k = st.k
    i = KICKS.index(kick)
    tr = row[V.tr:V.tr + VN.tr]
    w = KICKS.index(watch)
    ref = pose_of(tr)[w]
    if i < 3:
        plant = st.plant_values()
        plant[i] += size  # p_WB leads the plant values on both engines
        st.set_plant_values(plant)
    else:
        axis = np.zeros(3)
        axis[i - 3] = 1.0
        dq = np.concatenate([[math.cos(0.5 * size)], math.sin(0.5 * size) * axis])
        st.quat[:] = _quat_mul(st.quat.copy(), dq)
    st.refresh_truth()
    n = round(duration_s * rate)
    dev = np.full(n, np.nan)
    stopped = False
    for j in range(n):
        st.advance(k + j + 1)
        if st.stopped:
            stopped = True
            break
        dev[j] = pose_of(tr)[w] - ref
    t = np.arange(1, n + 1) / rate
    keep = ~np.isnan(dev)
    return SimulatedPush(t[keep], dev[keep], stopped)


# -------------------------------------------------------------------------------------------
# Closed forms, the whole analysis, tables and the figure
# -------------------------------------------------------------------------------------------
#: What the linearisation's thresholds are, in words (the JSON's ``local`` field).
LOCAL_NOTE = ("local: growth rates of infinitesimal disturbances about the steady push; 'no "
              "threshold' means no mode turns unstable on the force grid for small "
              "disturbances, not that a finite one is survived (a stuck tip never slides in "
              "the linear model): see the nonlinear margins (analyze stability --margin)")


def split_critical(critical: dict[str, float | None], forces: tuple[float, ...]
                   ) -> dict[str, Any]:
    """The JSON form of :func:`critical_forces`: numbers only where a threshold was found.

    ``critical_N[mode]``: the critical force [N], or None (stable on the grid, or unstable from
    its first force); ``unstable_from_first_force``: the modes already unstable at the grid's
    first force ``first_force_N`` (internally ``-forces[0]``), said as a list, not a number.
    """
    first = [m for m, v in critical.items() if v is not None and v < 0]
    return {"critical_N": {m: (None if v is None or v < 0 else v) for m, v in critical.items()},
            "unstable_from_first_force": first, "first_force_N": forces[0]}


def closed_forms(params: PlatformParams) -> dict[str, float]:
    """Hand-derived thresholds of the frictionless push, force fixed in W (measured angles) [N].

    Yaw and pitch each obey I s^3 + K_w s^2 + (K_R + K_I - f x_T) s + K_I c2 = 0 (rigid body,
    no lags): the static threshold is (K_R + K_I) / x_T, and Routh's condition
    K_w (K_R + K_I - f x_T) > I K_I c2 lowers it by I K_I c2 / (K_w x_T). ``I`` at l = 0.
    """
    from comshift.model.inertia import inertia_diag

    c, x_T = params.control, params.tip_x_m
    I0 = inertia_diag(0.0, params)
    out = {}
    for name, k in (("pitch", 1), ("yaw", 2)):
        static = (c.K_R[k] + c.K_I[k]) / x_T
        out[f"{name}_static_N"] = static
        out[f"{name}_routh_N"] = static - float(I0[k]) * c.K_I[k] * c.c2 / (c.K_w[k] * x_T)
    return out


@dataclass
class StabilityAnalysis:
    """A force sweep, the critical forces, and sweeps of other parameters (for one platform).

    Attributes:
        params: the platform.
        base: the case every sweep starts from.
        forces: the force grid [N].
        lins: the linearisations on that grid (None where the loop stopped).
        critical: critical force per mode at ``base`` [N] (see :func:`critical_forces`).
        sweeps: rows of :func:`parameter_sweep`.
    """

    params: PlatformParams
    base: StabilityCase
    forces: tuple[float, ...]
    lins: list[Linearisation | None]
    critical: dict[str, float | None]
    sweeps: list[dict[str, Any]]

    def growth_table(self) -> list[dict[str, Any]]:
        """Per force: the equilibrium's f_n [N] and the largest growth rate of each mode [1/s]."""
        rows = []
        for f, lin in zip(self.forces, self.lins, strict=True):
            g = {m: (None if lin is None or lin.growth(m) == -math.inf else lin.growth(m))
                 for m in MODES}
            rows.append({"push_N": f, "f_n_N": None if lin is None else lin.f_n_N,
                         "stopped": lin is None, "growth_1_s": g})
        return rows

    def as_json(self) -> dict[str, Any]:
        """Everything as JSON-ready values."""
        b = self.base
        return {
            "inputs": {"platform": self.params.name, "friction": b.friction
                       if b.friction is not None else self.params.contact.friction,
                       "plate_l_m": b.plate_l_m, "latency_added_s": b.latency_s,
                       "projection": b.projection, "sensors": b.sensors,
                       "v_eps_m_s": b.v_eps_m_s, "tip_x_m": self.params.tip_x_m,
                       "K_R": list(self.params.control.K_R), "K_I": list(self.params.control.K_I),
                       "K_w": list(self.params.control.K_w), "c2": self.params.control.c2,
                       "engine": b.engine},
            "closed_forms_N": closed_forms(self.params),
            **split_critical(self.critical, self.forces),
            "force_sweep": self.growth_table(),
            "sweeps": [{**{k: v for k, v in sw.items() if k != "critical_N"},
                        **split_critical(sw["critical_N"], self.forces)} for sw in self.sweeps],
            "local": LOCAL_NOTE,
        }

    def csv_rows(self) -> list[dict[str, Any]]:
        """Long-form table: one row per (table, parameter, value, mode)."""
        out = []
        def num(f: float | None) -> float | None:
            return None if f is None or f < 0 else f

        for r in self.growth_table():
            for m, g in r["growth_1_s"].items():
                out.append({"table": "growth", "parameter": "push_N", "value": r["push_N"],
                            "mode": m, "re_s_1_s": g, "critical_N": None,
                            "unstable_from_first_force": None})
        for m, f in self.critical.items():
            out.append({"table": "critical", "parameter": "base", "value": None, "mode": m,
                        "re_s_1_s": None, "critical_N": num(f),
                        "unstable_from_first_force": f is not None and f < 0})
        for sw in self.sweeps:
            for m, f in sw["critical_N"].items():
                out.append({"table": "critical", "parameter": sw["parameter"],
                            "value": sw["value"], "mode": m, "re_s_1_s": None,
                            "critical_N": num(f),
                            "unstable_from_first_force": f is not None and f < 0})
        return out


def analyse(params: PlatformParams, base: StabilityCase,
            forces: tuple[float, ...] = DEFAULT_FORCES,
            sweeps: dict[str, tuple[float, ...]] | None = None) -> StabilityAnalysis:
    """Force sweep, critical forces and parameter sweeps of ``base`` (see the module docstring).

    Args:
        params: the platform.
        base: the case.
        forces: increasing push forces [N].
        sweeps: parameter name (:data:`SWEEPS`) -> values.

    Raises:
        ComshiftInputError: a bad case, force grid or sweep.
    """
    if not forces or any(not math.isfinite(f) or f <= 0 for f in forces) or list(forces) != sorted(
            set(forces)):
        raise ComshiftInputError("stability forces: must be increasing, positive and finite")
    check_case(params, base)
    for name, values in (sweeps or {}).items():  # refuse a bad sweep before any work
        parameter_sweep(params, base, name, (), forces)
        for v in values:
            _sweep_case(params, base, name, float(v))
    lins = force_sweep(params, base, forces)
    crit = critical_forces(params, base, forces, lins)
    rows: list[dict[str, Any]] = []
    for name, values in (sweeps or {}).items():
        rows += parameter_sweep(params, base, name, values, forces)
    return StabilityAnalysis(params, base, tuple(forces), lins, crit, rows)


#: Modes whose largest growth rate stays below this are named in the title, not drawn [1/s].
FAST_MODE_1_S = -3.0
#: Modes within this of zero at every force are marked as on the zero line [1/s].
ON_ZERO_1_S = 1e-3
#: Marker shapes of the modes (modes on one line stay visible as nested rings).
MODE_MARKERS = ("o", "s", "D", "^", "v", "P", "X")


def plot_stability(res: StabilityAnalysis, path: str) -> None:
    """The figure: growth rate per mode against push force; critical forces against each sweep.

    The y range is that of the drawn data and zero; modes far from the boundary (largest
    growth below :data:`FAST_MODE_1_S`) are named, not drawn, and modes on the zero line
    (within :data:`ON_ZERO_1_S`) are named as such, each with its own marker.

    Args:
        res: from :func:`analyse`.
        path: PNG file to write (atomically: the old file or the new one, never a part).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = sorted({sw["parameter"] for sw in res.sweeps},
                   key=lambda n: (list(SWEEPS).index(n) if n in SWEEPS else len(SWEEPS), n))
    fig = Figure(figsize=(6.4 + 3.6 * len(names), 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 1 + len(names), squeeze=False)[0]
    ax = axes[0]
    table = res.growth_table()
    f = np.array([r["push_N"] for r in table])
    drawn, fast, flat = {}, [], []
    for m in MODES:
        g = np.array([np.nan if r["growth_1_s"][m] is None else r["growth_1_s"][m]
                      for r in table], dtype=float)
        if not np.isfinite(g).any():
            continue
        if np.nanmax(g) < FAST_MODE_1_S:  # far from the boundary: named, not drawn
            fast.append(f"{m} ({np.nanmax(g):.3g})")
            continue
        g = np.where(g < FAST_MODE_1_S, np.nan, g)
        drawn[m] = g
        if np.nanmax(np.abs(g)) < ON_ZERO_1_S:
            flat.append(m)
    ax.axhline(0.0, color="0.5", lw=0.8, ls="--", zorder=0)
    for k, (m, g) in enumerate(drawn.items()):
        ax.plot(f, g, marker=MODE_MARKERS[k % len(MODE_MARKERS)], ms=7 - 0.6 * k, mfc="none",
                lw=1.2, label=m + (" (on the zero line)" if m in flat else ""), zorder=3)
    for m, fc in res.critical.items():
        if fc is not None and fc > 0:
            ax.axvline(fc, color="0.6", ls=":", lw=0.8)
            ax.annotate(f"{m} {fc:.1f} N", (fc, 0.0), rotation=90, fontsize=7, va="bottom")
    ax.set_xlabel("push force f [N]")
    ax.set_ylabel("largest Re(s) of the mode [1/s]")
    b = res.base
    mu = b.friction if b.friction is not None else res.params.contact.friction
    title = f"linearised push: mu {mu:g}, l {b.plate_l_m:g} m, {b.projection} angles"
    notes = []
    if flat:
        notes.append(f"|Re s| < {ON_ZERO_1_S:g} 1/s (marginal): {', '.join(flat)}")
    if fast:
        notes.append(f"below {FAST_MODE_1_S:g} 1/s, not drawn: {', '.join(fast)}")
    ax.set_title(title + "".join("\n" + n for n in notes), fontsize=8)
    vals = np.concatenate([g[np.isfinite(g)] for g in drawn.values()]) if drawn else np.zeros(1)
    lo, hi = min(float(vals.min()), 0.0), max(float(vals.max()), 0.0)
    pad = 0.1 * (hi - lo) if hi > lo else 0.1
    ax.set_ylim(lo - pad, hi + pad)
    if drawn:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    units = {"friction": "mu [-]", "plate": "plate l [m]", "latency": "added latency [s]",
             "v_eps": "v_eps [m/s]", "span": "foam patch span s [m]"}
    for ax, name in zip(axes[1:], names, strict=True):
        rows = [sw for sw in res.sweeps if sw["parameter"] == name]
        x = np.array([sw["value"] for sw in rows])
        for m in (*MODES, STOPPED):
            y = np.array([np.nan if (v := sw["critical_N"].get(m)) is None or v < 0 else v
                          for sw in rows])
            if np.isfinite(y).any():
                ax.plot(x, y, marker="o", label=m)
        ax.set_xlabel(units.get(name, name))
        ax.set_ylabel("critical force [N]")
        ax.legend(fontsize=7)
    from comshift.sim.summary import atomic_write

    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
