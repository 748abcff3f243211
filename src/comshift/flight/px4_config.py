"""What PX4 needs to know about this vehicle (``comshift px4-config``).

PX4 flies the navigation phases itself (position control through its own control allocation) and
takes over on every failsafe, so its allocation must know the airframe comshift flies; and the
firmware must publish the rotor speeds comshift's wrench observer reads. This module computes,
from a platform parameter file and the flight configuration:

- **Control allocation geometry** (airframe "Multirotor with Tilt", ``CA_AIRFRAME = 8``): eight
  rotors ``CA_ROTOR<k>_*`` and one tilt servo ``CA_SV_TL0_*``. PX4 motor k is
  ``ActuatorMotors.control[k]``, so paper rotor i (docs/conventions.md, "Rotors") is
  ``CA_ROTOR<motors.index[i-1]>``. Positions are in PX4's body frame FRD relative to the centre of
  mass (PX4's "relative to center of gravity"): r_FRD = D (p_BRi - p_B,CoM), D = diag(1, -1, -1),
  the CoM at the plate position PX4 will fly with (``plate_m``, default 0, and
  ``vertical.com_z_m``). Thrust axes at tilt 0 are (0, 0, -1) (up); PX4's Multirotor-with-Tilt
  allocation does not read them (its rotors are ``FixedUpwards``), but they are written so that
  the values stay right under a configurable-axis airframe. ``CA_ROTOR<k>_CT`` is the
  thrust at full command, T_max,i = k_t,i Omega_max^2 (the per-rotor coefficients of the coaxial
  pairs), the normalisation of ``ActuatorMotors`` comshift sends
  (:func:`comshift.flight.config.motor_controls`). ``CA_ROTOR<k>_KM`` is PX4's torque/thrust
  ratio, positive for a rotor turning counter-clockwise seen from above: comshift's drag torque
  (-1)^i k_b,i Omega^2 along the FLU thrust axis gives KM_i = -(-1)^i k_b,i / k_t,i (rotor 1:
  +k_b / k_t). The back rotors 3, 4, 5, 8 are bound to tilt servo 1 (``CA_ROTOR<k>_TILT = 1``),
  ``CA_SV_TL0_MINA/MAXA`` = the servo map's ``tilt_min_deg``/``tilt_max_deg`` (PX4 interpolates the
  angle linearly over the servo's [-1, 1], as comshift commands it), ``CA_SV_TL0_TD = 0`` (towards
  front: a positive angle tilts the thrust toward +x, as comshift's a > 0 does).
  ``CA_SV_TL0_CT = 0`` (not used for control): PX4's tilt allocation would otherwise use the
  collective tilt for yaw (its default) and give up yaw by differential thrust, which a tilt of
  all four back rotors about y cannot provide (rotors on both sides of the tilt's axis: PX4 takes
  the yaw sign from one of them); with it PX4 keeps yaw by differential thrust, holds the tilt at
  0 deg (its offset -1 - 2 MINA / (MAXA - MINA) is the servo command of the angle 0) and flies an
  octocopter with upright axes, as comshift's navigation does.
- **Outputs**: ``<bank>_FUNC<p>`` = Motor ``motors.index[p-1] + 1`` (function 101 + index) on
  channels 1..8, so channel p drives paper rotor p; the tilt servo (Servo ``servo.index + 1``,
  201 + index) on ``servo_channel``.
- **Thrust model** ``THR_MDL_FAC``: PX4 applies it to every ``ActuatorMotors`` value on the way out,
  offboard commands included. With ``motors.thrust_model: normalized_thrust`` comshift sends
  T / T_max and PX4's curve must be the vehicle's, ``motors.thr_mdl_fac``; with ``throttle``
  comshift has inverted the curve itself and PX4's must be 0 (else it is inverted twice).
- **Offboard loss**: ``COM_OF_LOSS_T`` (default 0.5 s, as ``comshift sitl`` emulates it) and
  ``COM_OBL_RC_ACT = 5`` (Hold), the supervisor's own reaction to stale odometry. While the node is
  alive its supervisor hands over first (``supervisor.odometry_timeout_s``, 0.1 s); PX4's timeout
  catches a node that stopped, and with direct actuator control PX4 keeps the last motor command
  until then, so it is short, but longer than the odometry timeout and five heartbeat periods.
- **esc_status** over DDS: the ``dds_topics.yaml`` entry (``rt/fmu/out/esc_status``).

Every name written is checked against ``px4_params_v1_17.yaml`` (next to this module): the names,
types and ranges read from PX4-Autopilot's parameter definitions of the 1.17 line (the file names
each source file and commit, and the allocation code under ``allocation``). :func:`effectiveness`
rebuilds PX4's effectiveness matrix from written values with PX4's formula
(ActuatorEffectivenessRotors: thrust = CT a, moment = CT r x a - CT KM a; a tilted axis
Dcm(Euler(0, -angle, direction)) (0, 0, -1) = Rz(direction) Ry(-angle) (0, 0, -1), the angle
lerp(MINA, MAXA, (u + 1) / 2)); :func:`geometry_error` compares it with comshift's wrench map at
tilt 0 and tilted, and the command refuses to write a configuration that does not reproduce it.
At tilt 0 that is the matrix PX4's Multirotor-with-Tilt allocation uses; the tilted comparisons
check that ``CA_SV_TL0_MINA/MAXA/TD`` mean comshift's tilt in PX4's own terms (the tilted-axis rule
of its tiltrotor allocation), since PX4's multirotor-with-tilt allocation never tilts its axes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from comshift.errors import ComshiftInputError
from comshift.flight.config import FlightConfig, servo_controls
from comshift.flight.supervisor import SupervisorConfig
from comshift.model.aero import drag_coefficients, thrust_coefficients
from comshift.model.inertia import com_B
from comshift.model.wrench import BACK, N_ROTORS, SPIN_SIGN, params_rotor_positions, wrench_map
from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]

#: The pinned PX4 parameter definitions (see its header for the sources).
PINNED_FILE = Path(__file__).with_name("px4_params_v1_17.yaml")
#: FLU <-> FRD (and NED <-> W): the rotation by 180 deg about x.
D_FRD = np.diag([1.0, -1.0, -1.0])
#: PX4's airframe "Multirotor with Tilt".
CA_AIRFRAME_MC_TILT = 8
#: ``COM_OBL_RC_ACT`` Hold mode.
OBL_HOLD = 5
#: Default ``COM_OF_LOSS_T`` [s] (``comshift sitl`` emulates PX4 with it: ``OFFBOARD_LOSS_S``).
OFFBOARD_LOSS_S = 0.5
#: Output function numbers of Motor 1 and Servo 1 (output_functions.yaml; ActuatorMotors.msg).
FUNC_MOTOR1, FUNC_SERVO1 = 101, 201
#: MAV_PARAM_TYPE codes of QGroundControl's parameter files.
MAV_PARAM_TYPE = {"int32": 6, "float": 9}
#: The files one run writes (a folder holding any of them is a result: ``--force``).
RESULTS = ("comshift.params", "comshift.rc", "dds_topics_esc_status.yaml", "README.txt")
#: Output banks a configuration may use (pwm_out's param prefixes).
BANKS = ("PWM_MAIN", "PWM_AUX")


@dataclass(frozen=True)
class ParamSpec:
    """One PX4 parameter as the pinned definitions give it."""

    name: str
    type: str
    min: float | None
    max: float | None
    values: tuple[int, ...] | None
    source: str

    def check(self, value: float, what: str) -> None:
        """Raise a one-line error if ``value`` is not a valid value of this parameter."""
        if not math.isfinite(value):
            raise ComshiftInputError(f"{self.name} = {value} ({what}) is not a finite number")
        if self.type == "int32" and value != int(value):
            raise ComshiftInputError(f"{self.name} = {value} ({what}) must be a whole number")
        if self.values is not None and int(value) not in self.values:
            raise ComshiftInputError(f"{self.name} = {value:g} ({what}) is not one of PX4's "
                                     f"values {list(self.values)}")
        lo = -math.inf if self.min is None else self.min
        hi = math.inf if self.max is None else self.max
        if not lo <= value <= hi:
            raise ComshiftInputError(f"{self.name} = {value:g} ({what}) is outside PX4's range "
                                     f"[{lo:g}, {hi:g}]")


@lru_cache(maxsize=1)
def pinned_file() -> dict[str, Any]:
    """The pinned definitions file, parsed."""
    return yaml.safe_load(PINNED_FILE.read_text(encoding="utf-8"))


@lru_cache(maxsize=1)
def pinned() -> dict[str, ParamSpec]:
    """Every concrete parameter name of the pinned definitions (instances expanded)."""
    out: dict[str, ParamSpec] = {}
    for pattern, d in pinned_file()["parameters"].items():
        first, last = d.get("instances", [None, None])
        names = ([pattern] if first is None
                 else [pattern.replace("${i}", str(i)) for i in range(first, last + 1)])
        values = tuple(int(v) for v in d["values"]) if "values" in d else None
        for n in names:
            out[n] = ParamSpec(n, d["type"], d.get("min"), d.get("max"), values, d["source"])
    return out


@dataclass(frozen=True)
class Px4Param:
    """A parameter value to set on PX4, with where it comes from."""

    name: str
    value: float
    why: str

    @property
    def type(self) -> str:
        """``int32`` or ``float`` (the pinned definition's)."""
        return pinned()[self.name].type

    def text(self) -> str:
        """The value as PX4 and QGroundControl read it.

        Floats: the shortest decimal of the float32 PX4 stores (0.135, not 0.135000005).
        """
        if self.type == "int32":
            return str(int(self.value))
        return np.format_float_positional(np.float32(self.value), unique=True, trim="-")


def rotor_geometry(params: PlatformParams, plate_m: float = 0.0) -> dict[str, F64]:
    """Paper rotors 1..8 in PX4's terms, before any output mapping.

    Returns:
        ``r_FRD`` (8, 3) rotor centres relative to the CoM, FRD [m]; ``ct`` (8,) thrust at full
        command [N]; ``km`` (8,) PX4's moment ratio [m] (> 0: turning CCW seen from above);
        ``com_B`` (3,) the CoM used, in B [m].
    """
    c = com_B(plate_m, params)
    r = (params_rotor_positions(params) - c) @ D_FRD.T
    k_t = thrust_coefficients(params)
    ct = k_t * params.rotor.omega_max_rad_s**2
    km = -SPIN_SIGN * drag_coefficients(params) / k_t
    return {"r_FRD": r, "ct": ct, "km": km, "com_B": np.asarray(c, dtype=float)}


def _check_inputs(params: PlatformParams, cfg: FlightConfig, sup: SupervisorConfig,
                  plate_m: float, offboard_loss_s: float, bank: str, servo_channel: int) -> None:
    if not math.isfinite(plate_m) or not 0.0 <= plate_m <= params.plate.operational_max_m:
        raise ComshiftInputError(
            f"--plate-m {plate_m}: must be a plate position in [0, "
            f"{params.plate.operational_max_m:g}] m (plate.operational_max_m)")
    if cfg.servo.index != 0:
        raise ComshiftInputError(
            f"servo.index = {cfg.servo.index}: PX4's Multirotor-with-Tilt allocation drives its "
            "tilt servo as Servo 1, so the flight configuration must send the tilt on servo "
            "output 0")
    lo, hi = cfg.servo.tilt_min_deg, cfg.servo.tilt_max_deg
    if not -90.0 <= lo <= 0.0 <= hi <= 90.0:
        raise ComshiftInputError(
            f"servo tilt range [{lo:g}, {hi:g}] deg: PX4's tilt angles are in [-90, 90] deg and "
            "the range must hold 0 (PX4 flies with the tilt at 0 deg)")
    if bank not in BANKS:
        raise ComshiftInputError(f"--output-bank {bank!r}: one of {', '.join(BANKS)}")
    if not N_ROTORS < servo_channel <= 16:
        raise ComshiftInputError(f"--servo-channel {servo_channel}: a channel in 9..16 (1..8 "
                                 "carry the rotors)")
    floor = max(sup.odometry_timeout_s, 5.0 / cfg.heartbeat_hz)
    if not math.isfinite(offboard_loss_s) or not floor < offboard_loss_s <= 60.0:
        raise ComshiftInputError(
            f"--offboard-loss-s {offboard_loss_s}: must exceed the node's odometry timeout "
            f"(supervisor.odometry_timeout_s = {sup.odometry_timeout_s:g} s) and five heartbeat "
            f"periods ({5.0 / cfg.heartbeat_hz:g} s), and be at most 60 s (PX4's range)")


def px4_parameters(params: PlatformParams, cfg: FlightConfig,
                   sup: SupervisorConfig | None = None, *, plate_m: float = 0.0,
                   offboard_loss_s: float = OFFBOARD_LOSS_S, output_bank: str = "PWM_MAIN",
                   servo_channel: int = 9) -> list[Px4Param]:
    """The PX4 parameters of this vehicle (module docstring), each checked against PX4's range.

    Args:
        params: the platform parameters (the controller's copy is what comshift flies with).
        cfg: the flight configuration (motor and servo maps, heartbeat rate).
        sup: the supervisor's thresholds (None: the defaults).
        plate_m: plate position PX4 flies with [m] (the CoM the rotor positions are taken from).
        offboard_loss_s: ``COM_OF_LOSS_T`` [s].
        output_bank: ``PWM_MAIN`` or ``PWM_AUX``, the outputs the rotors and the servo are on.
        servo_channel: the bank's channel of the tilt servo (9..16).

    Raises:
        ComshiftInputError: one line for an input PX4 cannot take (a value out of its range, a
            servo map its allocation cannot follow).
    """
    sup = sup if sup is not None else SupervisorConfig()
    _check_inputs(params, cfg, sup, plate_m, offboard_loss_s, output_bank, servo_channel)
    g = rotor_geometry(params, plate_m)
    idx = list(cfg.motors.index)
    count = max(idx) + 1
    out: list[Px4Param] = [
        Px4Param("CA_AIRFRAME", CA_AIRFRAME_MC_TILT, "Multirotor with Tilt"),
        Px4Param("CA_ROTOR_COUNT", count, "PX4 motors 1..max(motors.index)+1"),
    ]
    rotor_of = {k: i for i, k in enumerate(idx)}
    for k in range(count):
        i = rotor_of.get(k)
        if i is None:  # an unused PX4 motor below the count: no thrust, so PX4 ignores it
            for s, v in (("PX", 0.0), ("PY", 0.0), ("PZ", 0.0), ("AX", 0.0), ("AY", 0.0),
                         ("AZ", -1.0), ("CT", 0.0), ("KM", 0.0), ("TILT", 0)):
                out.append(Px4Param(f"CA_ROTOR{k}_{s}", v, "no paper rotor on this motor"))
            continue
        rotor = f"paper rotor {i + 1}"
        r = g["r_FRD"][i]
        out += [
            Px4Param(f"CA_ROTOR{k}_PX", r[0], f"{rotor}: x_FRD from the CoM [m]"),
            Px4Param(f"CA_ROTOR{k}_PY", r[1], f"{rotor}: y_FRD (= -y_B) [m]"),
            Px4Param(f"CA_ROTOR{k}_PZ", r[2], f"{rotor}: z_FRD (= -z_B) [m]"),
            Px4Param(f"CA_ROTOR{k}_AX", 0.0, f"{rotor}: thrust axis at tilt 0, FRD"),
            Px4Param(f"CA_ROTOR{k}_AY", 0.0, f"{rotor}: thrust axis at tilt 0, FRD"),
            Px4Param(f"CA_ROTOR{k}_AZ", -1.0, f"{rotor}: thrust axis at tilt 0 (up), FRD"),
            Px4Param(f"CA_ROTOR{k}_CT", g["ct"][i], f"{rotor}: k_t,i Omega_max^2 [N]"),
            Px4Param(f"CA_ROTOR{k}_KM", g["km"][i],
                     f"{rotor}: -(-1)^i k_b,i / k_t,i [m] (> 0: CCW seen from above)"),
            Px4Param(f"CA_ROTOR{k}_TILT", 1 if i in BACK else 0,
                     f"{rotor}: {'tilted by tilt servo 1' if i in BACK else 'fixed'}"),
        ]
    out += [
        Px4Param("CA_SV_TL_COUNT", 1, "one servo tilts the four back rotors"),
        Px4Param("CA_SV_TL0_MINA", cfg.servo.tilt_min_deg, "servo.tilt_min_deg (servo at -1)"),
        Px4Param("CA_SV_TL0_MAXA", cfg.servo.tilt_max_deg, "servo.tilt_max_deg (servo at +1)"),
        Px4Param("CA_SV_TL0_TD", 0, "towards front: a > 0 tilts thrust toward +x"),
        Px4Param("CA_SV_TL0_CT", 0, "not for control: PX4 holds the tilt at 0 deg"),
    ]
    thr = cfg.motors.thr_mdl_fac if cfg.motors.thrust_model == "normalized_thrust" else 0.0
    out.append(Px4Param(
        "THR_MDL_FAC", thr,
        "motors.thr_mdl_fac (comshift sends normalized thrust)"
        if cfg.motors.thrust_model == "normalized_thrust"
        else "0: comshift inverts the thrust curve itself (motors.thrust_model: throttle)"))
    out += [
        Px4Param("COM_OF_LOSS_T", offboard_loss_s,
                 f"offboard loss after {offboard_loss_s:g} s without the heartbeat [s]"),
        Px4Param("COM_OBL_RC_ACT", OBL_HOLD, "Hold, as the supervisor's odometry failsafe"),
    ]
    for p in range(1, N_ROTORS + 1):
        k = idx[p - 1]
        out.append(Px4Param(f"{output_bank}_FUNC{p}", FUNC_MOTOR1 + k,
                            f"channel {p}: paper rotor {p} = Motor {k + 1}"))
    out.append(Px4Param(f"{output_bank}_FUNC{servo_channel}", FUNC_SERVO1 + cfg.servo.index,
                        f"channel {servo_channel}: the tilt servo = Servo {cfg.servo.index + 1}"))
    check_params(out)
    return out


def check_params(plist: Sequence[Px4Param]) -> None:
    """Every name in the pinned definitions, every value in its range, no name twice.

    Raises:
        ComshiftInputError: the first parameter that is not.
    """
    specs, seen = pinned(), set()
    for p in plist:
        if p.name not in specs:
            raise ComshiftInputError(f"{p.name}: not a parameter of PX4 {pinned_file()['release']} "
                                     f"as pinned in {PINNED_FILE.name}")
        if p.name in seen:
            raise ComshiftInputError(f"{p.name}: set twice")
        seen.add(p.name)
        specs[p.name].check(float(p.value), p.why)


def tilted_axis(angle_rad: float, direction_deg: float) -> F64:
    """PX4's thrust axis (FRD) of a rotor tilted by ``angle_rad`` towards ``direction_deg``.

    Rz(direction) Ry(-angle) applied to (0, 0, -1): (sin a, 0, -cos a) for direction 0.
    """
    a, d = angle_rad, math.radians(direction_deg)
    x, z = math.sin(a), -math.cos(a)
    return np.array([math.cos(d) * x, math.sin(d) * x, z])


def effectiveness(values: Mapping[str, float], servo_u: float = 0.0) -> F64:
    """PX4's effectiveness matrix (6, CA_ROTOR_COUNT) from parameter values, FRD.

    Rows: moment about the CoM (roll, pitch, yaw) [N m], then thrust (x, y, z) [N], per unit of
    each motor's normalised thrust command. Column k: axis a_k = the normalised
    ``CA_ROTOR<k>_A*``, or for a rotor bound to tilt servo n the axis :func:`tilted_axis` of the
    angle ``MINA + (servo_u + 1) / 2 (MAXA - MINA)`` of ``CA_SV_TL<n-1>_*``;
    thrust = CT a, moment = CT r x a - CT KM a (r = ``CA_ROTOR<k>_P*``); rotors with CT = 0 or
    a zero axis give a zero column.

    Args:
        values: parameter name -> value (at least the CA_ROTOR* and CA_SV_TL* of the rotors).
        servo_u: the tilt servos' normalised command in [-1, 1].
    """
    n = int(values["CA_ROTOR_COUNT"])
    E = np.zeros((6, n))
    for k in range(n):
        ct, km = float(values[f"CA_ROTOR{k}_CT"]), float(values[f"CA_ROTOR{k}_KM"])
        r = np.array([float(values[f"CA_ROTOR{k}_P{c}"]) for c in "XYZ"])
        tilt = int(values.get(f"CA_ROTOR{k}_TILT", 0))
        if tilt > 0 and tilt <= int(values.get("CA_SV_TL_COUNT", 0)):
            lo = math.radians(float(values[f"CA_SV_TL{tilt - 1}_MINA"]))
            hi = math.radians(float(values[f"CA_SV_TL{tilt - 1}_MAXA"]))
            a = tilted_axis(lo + 0.5 * (servo_u + 1.0) * (hi - lo),
                            float(values[f"CA_SV_TL{tilt - 1}_TD"]))
        else:
            a = np.array([float(values[f"CA_ROTOR{k}_A{c}"]) for c in "XYZ"])
            norm = float(np.linalg.norm(a))
            if norm <= 1e-12:
                continue
            a = a / norm
        if abs(ct) <= 1e-12:
            continue
        E[:3, k] = ct * np.cross(r, a) - ct * km * a
        E[3:, k] = ct * a
    return E


def comshift_effectiveness(params: PlatformParams, cfg: FlightConfig, tilt_rad: float,
                           plate_m: float = 0.0) -> F64:
    """The wrench map of comshift as PX4's effectiveness would read it (6, CA_ROTOR_COUNT), FRD.

    Column ``motors.index[i]`` is Omega_max^2 times column i of H(a) (``wrench_map`` with the
    rotor heights): the wrench of paper rotor i per unit of its normalised thrust command
    k_t,i Omega_i^2 / T_max,i, with the torque moved from O_B to the CoM
    (Gamma_CoM = Gamma_OB - p_B,CoM x F), both rotated to FRD, rows [moment; thrust].
    """
    H = wrench_map(tilt_rad, params, vertical=True) * params.rotor.omega_max_rad_s**2
    c = com_B(plate_m, params)
    F, G = H[:3], H[3:]
    G = G - np.cross(c, F.T).T
    idx = list(cfg.motors.index)
    E = np.zeros((6, max(idx) + 1))
    E[:3, idx] = D_FRD @ G
    E[3:, idx] = D_FRD @ F
    return E


def geometry_error(plist: Sequence[Px4Param], params: PlatformParams, cfg: FlightConfig,
                   plate_m: float = 0.0, tilts_deg: Sequence[float] = (0.0, 30.0, -45.0)) -> float:
    """Largest |PX4's effectiveness - comshift's wrench map| over ``tilts_deg`` [N or N m].

    PX4's side is built from the values as written (float32 text), at the servo command comshift
    sends for each tilt (:func:`comshift.flight.config.servo_controls`).
    """
    values = {p.name: float(p.text()) for p in plist}
    u = np.zeros(8)
    err = 0.0
    for deg in tilts_deg:
        a = math.radians(min(max(deg, cfg.servo.tilt_min_deg), cfg.servo.tilt_max_deg))
        servo_controls(a, cfg.servo, u)
        diff = effectiveness(values, float(u[cfg.servo.index])) - comshift_effectiveness(
            params, cfg, a, plate_m)
        err = max(err, float(np.max(np.abs(diff))))
    return err


# ------------------------------------------------------------------------------------ the files
def params_file_text(plist: Sequence[Px4Param], *, vehicle_id: int = 1,
                     component_id: int = 1) -> str:
    """QGroundControl's parameter file: ``vehicle component name value type`` per line, tabs."""
    lines = ["# Onboard parameters for Vehicle 1 (written by comshift px4-config)",
             "#",
             f"# Stack: PX4 Pro {pinned_file()['release']}",
             "# Vehicle: Multi-Rotor (Multirotor with Tilt)",
             "#",
             "# Vehicle-Id Component-Id Name Value Type"]
    lines += [f"{vehicle_id}\t{component_id}\t{p.name}\t{p.text()}\t{MAV_PARAM_TYPE[p.type]}"
              for p in plist]
    return "\n".join(lines) + "\n"


def rc_text(plist: Sequence[Px4Param], header: str = "") -> str:
    """An airframe-style startup script: one ``param set-default NAME VALUE`` per parameter."""
    lines = ["#!/bin/sh", "#", "# comshift px4-config: PX4 parameters of this vehicle, in the form "
             "of PX4's airframe files.", *(f"# {h}" for h in header.splitlines() if h), ""]
    for p in plist:  # NuttX's shell takes comments on lines of their own
        lines += [f"# {p.why}", f"param set-default {p.name} {p.text()}"]
    return "\n".join(lines) + "\n"


def dds_topics_text() -> str:
    """The ``dds_topics.yaml`` lines (under ``publications:``) that add ``esc_status``."""
    e = pinned_file()["dds_topics"]["esc_status"]
    return (f"  - topic: {e['topic']}\n"
            f"    type: {e['type']}\n"
            f"    rate_limit: {float(e['rate_limit']):g}.\n")


def parse_params_file(text: str) -> dict[str, tuple[float, int]]:
    """The name -> (value, MAV_PARAM_TYPE) of a QGroundControl parameter file."""
    out: dict[str, tuple[float, int]] = {}
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        _veh, _comp, name, value, typ = line.split("\t")
        out[name] = (float(value), int(typ))
    return out


def readme_text(plist: Sequence[Px4Param], *, platform: str, config: str, plate_m: float,
                cfg: FlightConfig, geometry_err: float) -> str:
    """README.txt of the output folder: what each file is and how to load it."""
    v = {p.name: p for p in plist}
    bank = next(p.name.rsplit("_FUNC", 1)[0] for p in plist if "_FUNC" in p.name)
    src = pinned_file()
    rows = []
    for i, k in enumerate(cfg.motors.index):
        spin = "CCW" if float(v[f"CA_ROTOR{k}_KM"].value) > 0 else "CW"
        pos = ", ".join(v[f"CA_ROTOR{k}_P{c}"].text() for c in "XYZ")
        rows.append(f"  rotor {i + 1}: {bank} {i + 1} -> Motor {k + 1} (CA_ROTOR{k}), "
                    f"FRD ({pos}) m, {spin} seen from above"
                    f"{', tilted' if int(v[f'CA_ROTOR{k}_TILT'].value) else ''}")
    servo_ch = [p for p in plist if p.name.startswith(bank) and int(p.value) >= FUNC_SERVO1]
    return f"""\
comshift px4-config: the firmware side of this vehicle, for PX4 {src['release']}
platform: {platform}; flight configuration: {config}; plate at {plate_m:g} m

Files
  comshift.params              QGroundControl parameter file (vehicle component name value type)
  comshift.rc                  the same values as `param set-default` lines (airframe-file form)
  dds_topics_esc_status.yaml   the dds_topics.yaml entry that publishes esc_status
  README.txt                   this file

1. Parameters. In QGroundControl: Vehicle Setup > Parameters > Tools > "Load from file...",
   choose comshift.params, then reboot the flight controller (CA_AIRFRAME and the output
   functions take effect after a reboot). Or put the lines of comshift.rc into a custom airframe
   file of your firmware (PX4's airframe files set their defaults with `param set-default`).
2. esc_status over DDS. PX4's default dds_topics.yaml does not publish esc_status (comshift's
   wrench observer reads the rotor speeds from rt/fmu/out/esc_status). Add the lines of
   dds_topics_esc_status.yaml under `publications:` in
   src/modules/uxrce_dds_client/dds_topics.yaml of PX4-Autopilot {src['release']}, build and flash
   that firmware. The ESCs must report telemetry (e.g. DShot telemetry) for esc_status to carry
   speeds.
3. Check in QGroundControl's Actuators page that each channel drives the rotor listed below, that
   each rotor turns as listed, and calibrate the tilt servo's PWM limits so that its -1 is
   {cfg.servo.tilt_min_deg:g} deg and +1 is {cfg.servo.tilt_max_deg:g} deg (servo.tilt_min_deg,
   servo.tilt_max_deg of the flight configuration), 0 deg the back rotors upright.

Outputs and geometry (positions relative to the CoM, PX4's body frame FRD)
{chr(10).join(rows)}
  tilt servo: {bank} {servo_ch[0].name.rsplit('FUNC', 1)[1]} -> Servo 1 (CA_SV_TL0), \
{v['CA_SV_TL0_MINA'].text()}..{v['CA_SV_TL0_MAXA'].text()} deg towards front

What else was set, and why
  CA_SV_TL0_CT = 0    the tilt is not used by PX4's controller: PX4 holds it at 0 deg and flies
                      the navigation phases and its failsafes as an octocopter with upright
                      rotors, yaw by differential thrust (PX4's default, 1, would take yaw from
                      the collective tilt, which this airframe cannot give). In offboard with
                      direct actuator control comshift commands the servo itself.
  THR_MDL_FAC = {v['THR_MDL_FAC'].text():<8} {v['THR_MDL_FAC'].why}
  COM_OF_LOSS_T = {v['COM_OF_LOSS_T'].text():<6} offboard heartbeat lost this long -> COM_OBL_RC_ACT
  COM_OBL_RC_ACT = 5  Hold (needs a position estimate: the motion capture fused by EKF2); the
                      node's own supervisor holds on stale odometry after
                      supervisor.odometry_timeout_s and lands after hold_then_land_s
  Not set: COM_RCL_EXCEPT / COM_DLL_EXCEPT (bit 2, Offboard: whether RC or GCS loss is ignored
  in offboard) and the RC setup are the operator's choice.

Self-check: PX4's effectiveness matrix rebuilt from these values reproduces comshift's wrench
map within {geometry_err:.1e} at tilt 0 (the matrix PX4 flies this airframe with) and at 30 and
-45 deg (PX4's tilted-axis rule for MINA, MAXA and TD).
"""


def write_px4_config(out_dir: str | Path, plist: Sequence[Px4Param], readme: str) -> list[Path]:
    """Write the four files of :data:`RESULTS` into ``out_dir`` (made if missing), as one set.

    Every file is first written whole to a temporary file in ``out_dir`` and flushed to disk; only
    when all four are, each is renamed over its name (``os.replace``, atomic on one file system).
    A failure while writing (a disk full) replaces nothing and leaves no temporary file; a process
    killed during the renames leaves every file either old or new, never truncated. The caller
    validates ``out_dir`` first (``check_out_dir``).
    """
    import os
    import tempfile

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    texts = {
        "comshift.params": params_file_text(plist),
        "comshift.rc": rc_text(plist, readme.splitlines()[1] if readme else ""),
        "dds_topics_esc_status.yaml": dds_topics_text(),
        "README.txt": readme,
    }
    umask = os.umask(0)
    os.umask(umask)
    staged: list[tuple[str, Path]] = []
    try:
        for name in RESULTS:
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
            staged.append((tmp, out / name))
            with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
                f.write(texts[name])
                f.flush()
                os.fsync(f.fileno())
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
    finally:
        for tmp, _ in staged:  # those not renamed (an error): never leave one behind
            Path(tmp).unlink(missing_ok=True)
    return [path for _, path in staged]
