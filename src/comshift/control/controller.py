"""The cascade controller of the paper (INTERACTION) plus a free-flight mode (NAVIGATION).

One :meth:`Controller.step` per control period ``dt = 1 / control.rate_hz``:

1. model at the measured plate position l: d = (m_S/m) l, I(l), tau_g(l);
2. force law: selective impedance (INTERACTION) or geometric position control (NAVIGATION),
   giving the desired attitude R_D = Rz(psi*) Ry(theta*) Rx(phi*) and body force (F1*, 0, F3*);
   the roll (INTERACTION) and the thrust-axis tilt (NAVIGATION) are limited to 45 deg;
3. geometric attitude law giving Gamma* (cancels tau_g);
4. allocation: tilt a* in closed form, then lambda = Omega^2 (pseudo-inverse or bounded);
5. plate command: rate-limited, clamped, moving only in INTERACTION (and in contact).

The controller is a discrete-time system: integrators and rate limits advance by ``dt`` per call;
``t`` is only recorded. It never imports MuJoCo and never reads the parameter object after
construction.

Mode switches are bumpless. At a switch the controller keeps the previous step's desired attitude
and body force y = (phi*, theta*, psi*, F1*, F3*) and evaluates the incoming law; their difference
is added to the incoming law's output and decays as exp(-t/blend_time_s), so the first step after
the switch commands exactly the previous step's attitude and thrust. Into INTERACTION the pitch and
yaw offsets enter before the force geometry (the roll and tilt then still realise the impedance
force with the offset pitch); into NAVIGATION all five offsets are added after the law, so the tilt
returns to 0 smoothly rather than at once. The attitude integral carries over (the attitude law is
the same in both modes); the navigation position integral restarts at 0 at every switch.

Integrators freeze while the allocation saturates (rotors outside [0, omega_max^2] or the tilt
guarded/clamped): conditional integration as anti-windup, on top of the component clamps.

Two implementations of :meth:`Controller.step` give the same answers. The plain one
(``Controller(..., fast=False)``, built from the functions of this package) is the reference. The
fast one (the default, ``fast=True``) packs the estimate and reference into one float64 row and
runs the compiled kernel :func:`comshift.vec.control.ctrl_step`, which evaluates the same
expressions in the same order; the bounded allocator's solver still runs in SciPy on the steps
that need it. ``tests/test_fast_paths.py`` holds the two paths equal to round-off.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from comshift.control.allocation import (
    TILT_MIN_BACK_THRUST_FRACTION,
    Allocator,
    AllocatorName,
    tilt_command,
)
from comshift.control.attitude import attitude_errors, attitude_torque, integrate_error
from comshift.control.impedance import (
    MIN_VERTICAL_FRACTION,
    ROLL_MAX_RAD,
    force_to_roll_and_body_force,
    impedance_force_W,
)
from comshift.control.navigation import (
    NAV_INTEGRAL_FORCE_FRACTION,
    NAV_MAX_TILT_RAD,
    collective_thrust,
    navigation_force_W,
    thrust_direction_attitude,
)
from comshift.control.plate import plate_limit_m, plate_step
from comshift.control.types import Command, Diagnostics, Estimate, Mode, Reference
from comshift.model import com_offset, gravity_torque_B, inertia_diag
from comshift.model.rotations import rpy_to_R
from comshift.params import PlatformParams

F64 = NDArray[np.float64]

_TWO_PI = 2.0 * math.pi
#: Blend weight below which the switch offsets are dropped [-].
_BLEND_EPS = 1e-12


def _wrap(x: float) -> float:
    """Angle wrapped to [-pi, pi] [rad]."""
    return math.remainder(x, _TWO_PI)


class Controller:
    """Interaction and navigation controller of the aerial manipulator.

    Args:
        params: platform parameters; the controller keeps its own copy and reads it only here.
        allocator: ``"pinv"`` (the paper's pseudo-inverse, clipped) or ``"bounded"``
            (box-constrained least squares, erratum 6).
        plate_requires_contact: move the plate only while ``Estimate.in_contact`` is True.
        blend_time_s: time constant of the bumpless mode-switch blend [s]; 0 switches hard.
        fast: run :meth:`step` on the compiled kernel (same answers as the plain path); False
            runs the plain implementation, the reference.

    Attributes:
        params: the controller's copy of the parameters.
        dt: control period 1 / control.rate_hz [s].
    """

    def __init__(
        self,
        params: PlatformParams,
        *,
        allocator: AllocatorName = "pinv",
        plate_requires_contact: bool = True,
        blend_time_s: float = 0.25,
        fast: bool = True,
    ) -> None:
        if blend_time_s < 0.0 or not math.isfinite(blend_time_s):
            raise ValueError(f"blend_time_s = {blend_time_s}: must be finite and >= 0")
        self.params = params.model_copy(deep=True)
        p = self.params
        c = p.control
        self.dt = 1.0 / c.rate_hz
        self.plate_requires_contact = bool(plate_requires_contact)
        self.blend_time_s = float(blend_time_s)
        self._m = p.mass.total_kg
        self._g = p.gravity_m_s2
        self._K_p = np.array(c.K_p)
        self._D = np.array(c.D)
        self._K_R = np.array(c.K_R)
        self._K_w = np.array(c.K_w)
        self._K_I = np.array(c.K_I)
        self._c2 = c.c2
        self._e_I_limit = c.integral_limit
        self._nav_K_p = np.array(c.nav_K_p)
        self._nav_K_d = np.array(c.nav_K_d)
        self._nav_K_i = np.array(c.nav_K_i)
        f_lim = NAV_INTEGRAL_FORCE_FRACTION * self._m * self._g
        self._e_pI_limit = np.where(
            self._nav_K_i > 0.0, f_lim / np.maximum(self._nav_K_i, 1e-300), np.inf
        )
        self._nav_max_tilt = NAV_MAX_TILT_RAD
        self._min_vertical = MIN_VERTICAL_FRACTION * self._m * self._g
        # I(l) = I0 + l^2 I2 and d = ratio l, from the model functions.
        self._I0 = inertia_diag(0.0, p)
        self._I2 = inertia_diag(1.0, p) - self._I0
        self._com_ratio = float(com_offset(1.0, p))
        self._L = p.geometry.arm_x_m
        self._a_min, self._a_max = p.tilt_range_rad
        self._tilt_x_min = 2.0 * self._L * TILT_MIN_BACK_THRUST_FRACTION * self._m * self._g
        self._plate_max = plate_limit_m(p)
        self._plate_speed = p.plate.speed_m_s
        self._alloc = Allocator(p, allocator)
        self._decay = math.exp(-self.dt / blend_time_s) if blend_time_s > 0.0 else 0.0
        self._kernel = None
        vc = None
        if fast and self._alloc.structured:
            try:
                from comshift.vec import control as vc
            except ImportError:  # no Numba: the plain path runs
                vc = None
        if vc is not None:
            self._vc = vc
            self._buf = np.zeros(vc.PACK_SIZE)  # [config | state | inputs], one kernel argument
            self._cc = self._buf[:vc.PACK_CS]
            self._cc[:] = vc.pack_config(self)
            self._cs = self._buf[vc.PACK_CS:vc.PACK_CI]
            self._ci = self._buf[vc.PACK_CI:]
            self._ci_R = self._ci[vc.CI_R:vc.CI_R + 9].reshape(3, 3)
            self._bounded = allocator == "bounded"
            self._kernel = vc.ctrl_step_packed
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def mode(self) -> Mode:
        """The mode of the last step (or the one set by :meth:`reset`)."""
        if self._kernel is not None:
            return Mode.INTERACTION if self._cs[self._vc.CS_MODE] else Mode.NAVIGATION
        return self._mode

    @property
    def fast(self) -> bool:
        """Whether :meth:`step` runs the compiled kernel."""
        return self._kernel is not None

    @property
    def kernel_config(self) -> np.ndarray | None:
        """The packed configuration row of the kernel (:mod:`comshift.vec.control`), or None."""
        return None if self._kernel is None else self._cc

    @property
    def allocator(self) -> Allocator:
        """The allocator (its ``wrench_map(a)`` is the H the controller uses)."""
        return self._alloc

    def reset(self, est: Estimate | None = None, mode: Mode = Mode.NAVIGATION) -> None:
        """Clear the integrators and the switch blend; start in ``mode``.

        Args:
            est: current estimate; the plate command starts at its (clamped) plate position.
                None defers that to the first :meth:`step`.
            mode: mode the controller is in before the first step; a first step in another
                mode switches without blending (there is no previous command to match).
        """
        self._mode = Mode(mode)
        self._e_I = np.zeros(3)
        self._e_pI = np.zeros(3)
        self._prev: tuple[float, float, float, float, float] | None = None
        self._blend = 0.0
        self._roll_limited = False
        self._pre = (0.0, 0.0)  # pitch, yaw offsets (INTERACTION, before the force geometry)
        self._post = (0.0, 0.0, 0.0, 0.0, 0.0)  # phi, theta, psi, F1, F3 offsets
        self._plate_cmd: float | None = (
            None if est is None else self._clamp_plate(float(est.plate_l_m))
        )
        if self._kernel is not None:
            self._vc.reset_state(
                self._cs,
                1.0 if self._mode is Mode.INTERACTION else 0.0,
                None if est is None else float(est.plate_l_m),
                self._plate_max,
            )

    def _clamp_plate(self, l: float) -> float:
        return min(max(l, 0.0), self._plate_max)

    # ------------------------------------------------------------------ laws
    def _law(
        self, mode: Mode, ref: Reference, e_p: F64, e_v: F64, R: F64
    ) -> tuple[F64, float, float, float, float, float]:
        """The mode's force law: (F_law_W, phi, theta, psi, F1, F3) before the post offsets."""
        if mode is Mode.INTERACTION:
            F = impedance_force_W(
                e_p, e_v, ref.a_WD, m=self._m, g=self._g, K_p=self._K_p, D=self._D
            )
            b = self._blend
            theta = ref.pitch_rad + self._pre[0] * b
            psi = ref.yaw_rad + self._pre[1] * b
            phi, F1, F3, self._roll_limited = force_to_roll_and_body_force(
                F, theta, psi, ROLL_MAX_RAD, self._min_vertical
            )
            return F, phi, theta, psi, F1, F3
        F = navigation_force_W(
            e_p,
            e_v,
            self._e_pI,
            ref.a_WD,
            m=self._m,
            g=self._g,
            K_p=self._nav_K_p,
            K_d=self._nav_K_d,
            K_i=self._nav_K_i,
        )
        psi = ref.yaw_rad
        phi, theta = thrust_direction_attitude(F, psi, self._nav_max_tilt)
        self._roll_limited = False
        return F, phi, theta, psi, 0.0, collective_thrust(F, R)

    def _switch(
        self, mode: Mode, ref: Reference, e_p: F64, e_v: F64, R: F64
    ) -> tuple[F64, float, float, float, float, float]:
        """Enter ``mode``: reset the position integral and set up the bumpless blend."""
        self._mode = mode
        self._e_pI = np.zeros(3)
        self._pre = (0.0, 0.0)
        self._post = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._blend = 0.0
        prev = self._prev
        if prev is None or self._decay == 0.0:
            return self._law(mode, ref, e_p, e_v, R)
        self._blend = 1.0
        if mode is Mode.INTERACTION:
            self._pre = (prev[1] - ref.pitch_rad, _wrap(prev[2] - ref.yaw_rad))
        law = self._law(mode, ref, e_p, e_v, R)
        _, phi, theta, psi, F1, F3 = law
        self._post = (
            _wrap(prev[0] - phi),
            prev[1] - theta,
            _wrap(prev[2] - psi),
            prev[3] - F1,
            prev[4] - F3,
        )
        return law

    # ------------------------------------------------------------------ step
    def step(self, t: float, est: Estimate, ref: Reference) -> tuple[Command, Diagnostics]:
        """One control step.

        Args:
            t: time [s] (recorded only; the controller advances by ``dt`` per call).
            est: state estimate (arrays as documented in :class:`Estimate`).
            ref: reference; ``ref.mode`` selects the law, a change of it is a mode switch.

        Returns:
            (command, diagnostics). Their arrays are new every step. A non-finite estimate
            gives a non-finite command (no exception); call :meth:`reset` before reusing.
        """
        if self._kernel is not None:
            return self._step_fast(t, est, ref)
        return self._step_plain(t, est, ref)

    def _step_fast(self, t: float, est: Estimate, ref: Reference) -> tuple[Command, Diagnostics]:
        """:meth:`step` on the compiled kernel: pack, run, unpack into fresh arrays."""
        vc = self._vc
        mode = ref.mode
        if mode is not Mode.INTERACTION and mode is not Mode.NAVIGATION:
            mode = Mode(mode)  # also accepts the value string; raises on anything else
        vc.pack_inputs(self._ci, self._ci_R, est, ref, mode is Mode.INTERACTION)
        co = self._kernel(self._buf)
        x = co.tolist()
        if self._bounded and x[vc.CO_ROTOR_SAT]:
            self._bounded_fix(co, x)
            x = co.tolist()
        return vc.unpack(co, x, t, mode)  # type: ignore[return-value]

    def _bounded_fix(self, co: F64, x: list[float]) -> None:
        """Replace the kernel's clipped speeds by the bounded solver's, as the plain path does."""
        vc = self._vc
        lam = x[vc.CO_LAM:vc.CO_LAM + 8]
        if not math.isfinite(min(lam) + max(lam)):
            return
        a = x[vc.CO_TILT]
        wrench = co[vc.CO_WRENCH:vc.CO_WRENCH + 6]
        lam_cmd = self._alloc._bounded(a, wrench)
        co[vc.CO_LAM_CMD:vc.CO_LAM_CMD + 8] = lam_cmd
        co[vc.CO_OMEGA:vc.CO_OMEGA + 8] = np.sqrt(lam_cmd)
        co[vc.CO_RESID:vc.CO_RESID + 6] = wrench - self._alloc.achieved(a, lam_cmd)

    def _step_plain(self, t: float, est: Estimate, ref: Reference) -> tuple[Command, Diagnostics]:
        """:meth:`step` by the plain implementation (the reference of the fast path)."""
        mode = ref.mode
        R = est.R_WB
        w = est.w_WB_B
        e_p = est.p_WB - ref.p_WD
        e_v = est.v_WB_W - ref.v_WD if ref.v_WD is not None else np.array(est.v_WB_W, float)
        l = float(est.plate_l_m)
        d = self._com_ratio * l
        I = self._I0 + (l * l) * self._I2
        tau_g = gravity_torque_B(R, d, self._m, self._g)

        if mode is not self._mode:
            mode = Mode(mode)  # also accepts the value string; raises on anything else
        if mode is self._mode:
            F_law, phi, theta, psi, F1, F3 = self._law(mode, ref, e_p, e_v, R)
        else:
            F_law, phi, theta, psi, F1, F3 = self._switch(mode, ref, e_p, e_v, R)
        b = self._blend
        if b:
            o = self._post
            phi += o[0] * b
            theta += o[1] * b
            psi += o[2] * b
            F1 += o[3] * b
            F3 += o[4] * b

        R_D = rpy_to_R(phi, theta, psi)
        e_R, e_w = attitude_errors(R, R_D, w)
        e_I = self._e_I
        Gamma = attitude_torque(
            e_R, e_w, e_I, w, I, tau_g, K_R=self._K_R, K_w=self._K_w, K_I=self._K_I
        )
        g0, g1, g2 = Gamma.tolist()

        if mode is Mode.NAVIGATION and not b:
            a_cmd = a_raw = 0.0
            tilt_sat = False
        else:
            a_cmd, a_raw, tilt_sat = tilt_command(
                F1, F3, g1, L=self._L, a_min=self._a_min, a_max=self._a_max, x_min=self._tilt_x_min
            )
        wrench = np.array([F1, 0.0, F3, g0, g1, g2])
        alloc = self._alloc.allocate(a_cmd, wrench)

        e_pI = self._e_pI
        frozen = alloc.saturated or tilt_sat
        if not frozen:
            self._e_I = integrate_error(
                e_I, e_w, e_R, c2=self._c2, dt=self.dt, limit=self._e_I_limit
            )
            if mode is Mode.NAVIGATION:
                lim = self._e_pI_limit
                self._e_pI = np.minimum(np.maximum(e_pI + self.dt * e_p, -lim), lim)

        plate_cmd = self._plate_cmd
        if plate_cmd is None:
            plate_cmd = self._clamp_plate(l)
        allowed = mode is Mode.INTERACTION and (est.in_contact or not self.plate_requires_contact)
        speed = self._plate_speed if ref.plate_speed_m_s is None else ref.plate_speed_m_s
        plate_cmd, blocked = plate_step(
            plate_cmd,
            float(ref.plate_target_m),
            max_step=speed * self.dt,
            l_max=self._plate_max,
            allowed=allowed,
        )
        self._plate_cmd = plate_cmd

        self._prev = (phi, theta, psi, F1, F3)
        if b:
            b_next = b * self._decay
            if b_next < _BLEND_EPS:
                b_next = 0.0
                self._pre = (0.0, 0.0)
                self._post = (0.0, 0.0, 0.0, 0.0, 0.0)
            self._blend = b_next

        F_B = np.array([F1, 0.0, F3])
        cmd = Command(omega_rad_s=alloc.omega, tilt_rad=a_cmd, plate_target_m=plate_cmd)
        diag = Diagnostics(
            t=t,
            mode=mode,
            e_p_W=e_p,
            e_v_W=e_v,
            e_R=e_R,
            e_w=e_w,
            e_I=e_I,
            e_pI_W=e_pI,
            F_law_W=F_law,
            F_des_W=R_D @ F_B,
            F_des_B=F_B,
            Gamma_des_B=Gamma,
            roll_des_rad=phi,
            pitch_des_rad=theta,
            yaw_des_rad=psi,
            tilt_des_rad=a_raw,
            tilt_cmd_rad=a_cmd,
            lambda_des=alloc.lambda_des,
            lambda_cmd=alloc.lambda_cmd,
            wrench_des_B=wrench,
            wrench_residual_B=alloc.residual,
            rotor_saturated=alloc.saturated,
            tilt_saturated=tilt_sat,
            plate_blocked=blocked,
            roll_limited=self._roll_limited,
            integrators_frozen=frozen,
            blend=b,
            d_m=d,
            I_diag=I,
        )
        return cmd, diag
