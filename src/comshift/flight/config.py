"""The flight configuration (``comshift fly --config FLIGHT.yaml``): DDS, actuators, timing.

Everything the flight node needs beyond the platform parameters and the plan: where PX4 is on DDS,
how the paper's eight rotors and the tilt servo map onto PX4's actuator outputs, the loop rate,
the failsafe thresholds and the plate servo. Every key is optional; a file holds only what differs
from the defaults. Invalid files give one line naming the field and the rule (exit status 2).

Example::

    namespace: ""              # topics rt/fmu/... ; "uav1" gives rt/uav1/fmu/...
    domain_id: 0               # default: $ROS_DOMAIN_ID, else 0
    rate_hz: 250
    motors:
      index: [0, 1, 2, 3, 4, 5, 6, 7]  # PX4 motor output of paper rotor 1..8
      thrust_model: normalized_thrust    # or throttle, with thr_mdl_fac as PX4's THR_MDL_FAC
    servo: {index: 0, tilt_min_deg: -90, tilt_max_deg: 90}
    interfaces: loopback       # or default: Cyclone's own choice (all interfaces: the network)
    dds_config: cyclone.xml    # Cyclone DDS XML merged after comshift's (and $CYCLONEDDS_URI)
    security: {dir: dds-security, name: node}  # DDS Security (comshift dds-security init)
    contact_margin_m: 0.01     # the tip touches from this distance before the wall ...
    contact_max_compression_m: 0.03  # ... to this depth past it (deeper: no wall there)
    supervisor: {odometry_timeout_s: 0.1}
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    field_validator,
    model_validator,
)

from comshift.errors import ComshiftInputError
from comshift.params.load import read_yaml, validate

#: PX4's ``ActuatorMotors.control`` and ``ActuatorServos.control`` lengths.
N_MOTOR_OUTPUTS = 12
N_SERVO_OUTPUTS = 8
#: ESCs PX4's ``EscStatus`` reports (``CONNECTED_ESC_MAX``): the rotor speeds the node reads.
N_ESC_REPORTS = 8
#: Control rates the node flies [Hz]: PX4's offboard direct actuator control wants a steady
#: stream well above its 2 Hz heartbeat, and the 0.1 s odometry timeout several cycles;
#: PX4's allocator and the ESC outputs run at most ~1 kHz.
FLIGHT_RATE_HZ = (50.0, 1000.0)
#: Longest plan flown [s] (the log is allocated for it up front).
MAX_PLAN_S = 3600.0
#: Largest share of the rotors' total thrust the hover may take (a margin to control with).
MAX_HOVER_SHARE = 0.8


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MotorMap(_Frozen):
    """Paper rotors onto PX4 motor outputs, and PX4's thrust model.

    Attributes:
        index: PX4 motor output (0..11) of each paper rotor 1..8 (docs/conventions.md, "Rotors").
        thrust_model: ``normalized_thrust``: ``ActuatorMotors`` carries T / T_max and PX4 applies
            its own thrust curve; ``throttle``: comshift inverts PX4's curve
            T / T_max = f u^2 + (1 - f) u itself (f = ``thr_mdl_fac``) and sends u.
        thr_mdl_fac: PX4's ``THR_MDL_FAC`` f in [0, 1].
    """

    index: Annotated[list[StrictInt], Field(
        min_length=8, max_length=8,
        description="PX4 motor output (0..7) of each paper rotor 1..8")] = list(range(8))
    thrust_model: Annotated[Literal["normalized_thrust", "throttle"], Field(
        description="normalized_thrust: ActuatorMotors carries T / T_max (PX4 applies its "
        "curve); throttle: comshift inverts PX4's curve with thr_mdl_fac")] = "normalized_thrust"
    thr_mdl_fac: Annotated[float, Field(
        ge=0.0, le=1.0, description="PX4's THR_MDL_FAC f: T / T_max = f u^2 + (1 - f) u "
        "(thrust_model: throttle)")] = 0.0

    @field_validator("index")
    @classmethod
    def _outputs(cls, v: list[int]) -> list[int]:
        if any(not 0 <= i < N_ESC_REPORTS for i in v) or len(set(v)) != len(v):
            raise ValueError(f"motors.index = {v}: eight different outputs in 0..7 (PX4's "
                             f"EscStatus reports {N_ESC_REPORTS} ESCs, the rotor speeds read "
                             "back)")
        return v


class ServoMap(_Frozen):
    """The back-rotor tilt onto a PX4 servo output (linear: -1 at ``tilt_min``, +1 at ``max``)."""

    index: Annotated[StrictInt, Field(
        ge=0, lt=N_SERVO_OUTPUTS, description="PX4 servo output of the back-rotor tilt")] = 0
    tilt_min_deg: Annotated[float, Field(
        ge=-180.0, le=180.0, allow_inf_nan=False,
        description="tilt a at servo output -1 (a > 0 tilts thrust toward the wall)")] = -90.0
    tilt_max_deg: Annotated[float, Field(
        ge=-180.0, le=180.0, allow_inf_nan=False, description="tilt a at servo output +1")] = 90.0

    @model_validator(mode="after")
    def _range(self) -> ServoMap:
        if not self.tilt_min_deg < self.tilt_max_deg:
            raise ValueError(f"servo: tilt_min_deg = {self.tilt_min_deg} must be below "
                             f"tilt_max_deg = {self.tilt_max_deg}")
        return self


class Security(_Frozen):
    """DDS Security: a participant of a folder made by ``comshift dds-security init``.

    Attributes:
        dir: the folder (its CA, governance and each participant's identity and permissions).
        name: this participant (``node`` for ``fly``, ``vehicle`` for ``sitl`` by convention).
    """

    dir: Annotated[Path, Field(description="folder made by comshift dds-security init (CA, "
                                           "governance, identities, permissions)")]
    name: Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_-]*$",
                               description="this participant: node for fly, vehicle for sitl")]


class FlightConfig(_Frozen):
    """The flight node's configuration (module docstring)."""

    # a ROS 2 / PX4 namespace: a letter or underscore first (rt/9uav is no valid topic name)
    namespace: Annotated[str, Field(
        pattern=r"^([A-Za-z_][A-Za-z0-9_]*)?$",
        description="PX4's uXRCE-DDS namespace: '' gives topics rt/fmu/..., NS rt/NS/fmu/...")] = ""
    domain_id: Annotated[StrictInt | None, Field(
        ge=0, le=232, description="DDS domain id; null: $ROS_DOMAIN_ID, else 0")] = None
    interfaces: Annotated[Literal["loopback", "default"], Field(
        description="loopback: DDS on this computer only (unicast to 127.0.0.1); default: "
        "Cyclone's choice, every network the computer is on")] = "loopback"
    dds_config: Annotated[Path | None, Field(
        description="Cyclone DDS XML merged after comshift's and $CYCLONEDDS_URI (relative to "
        "this file)")] = None
    security: Annotated[Security | None, Field(
        description="DDS Security participant (null: off)")] = None
    rate_hz: Annotated[float, Field(
        ge=FLIGHT_RATE_HZ[0], le=FLIGHT_RATE_HZ[1],
        description="control rate when the plan sets none (control_rate_hz)")] = 250.0
    wait_for_vehicle_s: Annotated[float, Field(
        gt=0.0, le=60.0, description="how long fly waits for valid odometry")] = 10.0
    heartbeat_hz: Annotated[float, Field(
        ge=2.0, le=1000.0, description="OffboardControlMode rate, and at once on a change of "
        "mode (PX4 wants > 2 Hz)")] = 50.0
    cycle: Annotated[Literal["auto", "odometry", "clock"], Field(
        description="when a control cycle runs: 'odometry' on each odometry sample's arrival "
        "(at the latest 1.5 periods after the last cycle), 'clock' on the node's deadline "
        "clock, 'auto' on odometry when the vehicle's odometry comes at the control rate "
        "(within 10 %), else on the clock")] = "auto"
    realtime_priority: Annotated[StrictInt, Field(
        ge=0, le=98, description="SCHED_FIFO priority of fly's and sitl's threads while they "
        "fly (0: off; 1..98 needs root or CAP_SYS_NICE; comshift.flight.realtime)")] = 0
    odometry_hz: Annotated[float, Field(
        ge=10.0, le=1000.0, description="the SITL vehicle's vehicle_odometry rate [Hz] (PX4 "
        "1.17's dds_topics.yaml rate_limit is 100; a firmware with it at the control rate lets "
        "the node cycle on each sample)")] = 100.0
    motors: Annotated[MotorMap, Field(description="rotors onto PX4 motor outputs")] = MotorMap()
    servo: Annotated[ServoMap, Field(description="the tilt onto a PX4 servo output")] = ServoMap()
    contact_margin_m: Annotated[float, Field(
        ge=0.0, le=0.2, description="the tip counts as touching from this far before the "
        "plan's wall")] = 0.01
    contact_max_compression_m: Annotated[float, Field(
        gt=0.0, le=0.5, description="... to this deep past it (deeper: no wall there)")] = 0.03
    supervisor: Annotated[dict[str, Any], Field(
        description="failsafe thresholds (comshift.flight.supervisor.SupervisorConfig)")] = {}
    plate: Annotated[dict[str, Any] | None, Field(
        description="the plate's Dynamixel servo (comshift.flight.plate.PlateServoConfig); "
        "null: no feedback, the plate taken to follow its command")] = None

    def resolved_domain_id(self) -> int:
        """The DDS domain: this file's, else ``$ROS_DOMAIN_ID`` (as ROS 2), else 0.

        Raises:
            ComshiftInputError: ``ROS_DOMAIN_ID`` is not a whole number in 0..232.
        """
        if self.domain_id is not None:
            return self.domain_id
        raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if not raw:
            return 0
        if not raw.isdigit() or int(raw) > 232:
            raise ComshiftInputError(f"ROS_DOMAIN_ID = {raw!r}: must be a whole number 0..232")
        return int(raw)


#: Units of keys by the end of their name (the longest ending that matches wins).
_UNITS = {"_hz": "Hz", "_s": "s", "_m": "m", "_deg": "deg", "_m_s": "m/s", "_rad_s": "rad/s",
          "_m_s2": "m/s^2", "_rad": "rad", "_m_per_rev": "m/rev", "_ticks": "ticks",
          "ticks_per_rev": "ticks/rev", "baud": "bit/s"}


def _unit(name: str) -> str:
    ends = [e for e in _UNITS if name == e or name.endswith(e)]
    return _UNITS[max(ends, key=len)] if ends else "-"


def _doc_attributes(cls: type) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style class docstring: name -> text."""
    import inspect
    import re

    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    inside, name = False, None
    for line in doc.splitlines():
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if line and not line.startswith(" "):
            break
        m = re.match(r"^    (\w+)(?:, \w+)*: (.*)$", line)
        if m:
            name = m.group(1)
            out[name] = m.group(2).strip()
        elif name is not None and line.strip():
            out[name] += " " + line.strip()
    return out


def _range(field: Any) -> str:
    import typing

    import annotated_types as at

    lo = hi = None
    for m in field.metadata:
        if isinstance(m, at.Ge):
            lo = f"[{m.ge:g}"
        elif isinstance(m, at.Gt):
            lo = f"({m.gt:g}"
        elif isinstance(m, at.Le):
            hi = f"{m.le:g}]"
        elif isinstance(m, at.Lt):
            hi = f"{m.lt:g})"
    if lo is None and hi is None:
        if typing.get_origin(field.annotation) is Literal:
            return "one of " + " | ".join(map(str, typing.get_args(field.annotation)))
        return "-"
    return f"{lo or '(-inf'}, {hi or 'inf)'}"


def config_reference() -> list[tuple[str, str, str, str, str]]:
    """Every key of the flight configuration: (key, default, unit, range, meaning).

    Generated from the models: :class:`FlightConfig` and its sections (their Field
    descriptions), ``supervisor`` (:class:`~comshift.flight.supervisor.SupervisorConfig`: its
    documented meaning, and why its range) and ``plate``
    (:class:`~comshift.flight.plate.PlateServoConfig`, its Field descriptions).
    """
    import json
    import re

    from comshift.flight.plate import PlateServoConfig
    from comshift.flight.supervisor import RULES, SupervisorConfig

    def show(v: Any) -> str:
        if isinstance(v, BaseModel):
            return "(section)"
        if isinstance(v, Path):
            return str(v)
        return json.dumps(v) if not isinstance(v, float) else f"{v:g}"

    rows: list[tuple[str, str, str, str, str]] = []

    def walk(model: type[BaseModel], prefix: str) -> None:
        docs = _doc_attributes(model)
        for name, f in model.model_fields.items():
            key = prefix + name
            sub = f.annotation if isinstance(f.annotation, type) else None
            if name == "supervisor" and model is FlightConfig:
                rows.append((key, "{}", "-", "-", f.description or ""))
                sdocs = _doc_attributes(SupervisorConfig)
                for sn, sf in SupervisorConfig.model_fields.items():
                    # less the docstring's "(default, [range] unit)": the columns say it
                    meaning = re.sub(r" \((?:[^()]|\([^()]*\])*\)(?=\.?$|:)", "",
                                     sdocs.get(sn, "")).rstrip(".")
                    if sn == "disable":
                        meaning = f"rules switched off by name, each logged: one of " \
                                  f"{', '.join(RULES)}"
                    why = f" (why this range: {sf.description})" if sf.description else ""
                    rows.append((f"{key}.{sn}", show(sf.default), _unit(sn), _range(sf),
                                 meaning + why))
                continue
            if name == "plate" and model is FlightConfig:
                rows.append((key, "null", "-", "-", f.description or ""))
                walk(PlateServoConfig, key + ".")
                continue
            if name == "security" and model is FlightConfig:
                rows.append((key, "null", "-", "-", f.description or ""))
                walk(Security, key + ".")
                continue
            if sub is not None and issubclass(sub, BaseModel):
                rows.append((key, "(section)", "-", "-", f.description or docs.get(name, "")))
                walk(sub, key + ".")
                continue
            default = "(required)" if f.is_required() else show(f.default)
            rows.append((key, default, _unit(name), _range(f),
                         f.description or docs.get(name, "")))

    walk(FlightConfig, "")
    return rows


def format_config_reference() -> str:
    """:func:`config_reference` as text: one key a line (key = default [unit] range: meaning)."""
    lines = ["# comshift flight configuration (comshift fly --config FLIGHT.yaml): every key is "
             "optional but plate.port;", "# key = default  [unit]  range  meaning"]
    for key, default, unit, rng, meaning in config_reference():
        lines.append(f"{key} = {default}  [{unit}]  {rng}  {meaning}")
    return "\n".join(lines) + "\n"


def load_flight_config(path: str | Path | None) -> FlightConfig:
    """The flight configuration of ``path`` (None: the defaults).

    Raises:
        ComshiftInputError: a missing or malformed file, an unknown key or a broken rule.
    """
    if path is None:
        return FlightConfig()
    p = Path(path)
    cfg = validate(FlightConfig, read_yaml(p), str(p))
    from comshift.flight.supervisor import SupervisorConfig

    SupervisorConfig.from_mapping(cfg.supervisor)  # its errors now, as the file's
    if cfg.dds_config is not None:  # relative to the file, as a user reads it
        dds = cfg.dds_config if cfg.dds_config.is_absolute() else p.parent / cfg.dds_config
        if not dds.is_file():
            raise ComshiftInputError(f"{p}: dds_config = {str(cfg.dds_config)!r}: no such file")
        cfg = cfg.model_copy(update={"dds_config": dds.resolve()})
    if cfg.security is not None and not cfg.security.dir.is_absolute():
        sec = cfg.security.model_copy(update={"dir": (p.parent / cfg.security.dir).resolve()})
        cfg = cfg.model_copy(update={"security": sec})
    return cfg


def check_for_flight(plan: Any, params: Any, cfg: FlightConfig) -> None:
    """Refuse a plan, parameters or configuration that cannot be flown (one line each).

    Checks the control rate (``plan.control_rate_hz`` or ``cfg.rate_hz``) against
    :data:`FLIGHT_RATE_HZ`, the plan's duration against :data:`MAX_PLAN_S`, and that the
    controller's parameters describe a vehicle that can hover with a margin: finite positive
    mass and gravity, finite positive rotor limits, m g below :data:`MAX_HOVER_SHARE` of the
    eight rotors' thrust sum k_t omega_max^2.

    Raises:
        ComshiftInputError: the first rule broken.
    """
    from comshift.model.wrench import thrust_coefficients

    rate = plan.control_rate_hz or cfg.rate_hz
    lo, hi = FLIGHT_RATE_HZ
    if not lo <= rate <= hi:
        raise ComshiftInputError(f"control_rate_hz = {rate:g}: flight needs {lo:g}..{hi:g} Hz "
                                 "(PX4's offboard actuator stream, the odometry timeout)")
    if not 0.0 < plan.duration_s <= MAX_PLAN_S:
        raise ComshiftInputError(f"plan duration {plan.duration_s:g} s: flight takes plans of "
                                 f"at most {MAX_PLAN_S:g} s")
    m, g = float(params.mass.total_kg), float(params.gravity_m_s2)
    t_max = thrust_coefficients(params) * float(params.rotor.omega_max_rad_s) ** 2
    total = float(np.sum(t_max))
    for name, x in (("controller mass.total_kg", m), ("controller gravity_m_s2", g),
                    ("controller rotor thrust sum k_t omega_max^2 [N]", total)):
        if not (math.isfinite(x) and x > 0.0):
            raise ComshiftInputError(f"{name} = {x:g}: must be finite and positive to fly")
    if not m * g <= MAX_HOVER_SHARE * total:
        raise ComshiftInputError(
            f"controller mass.total_kg = {m:.4g}: the hover m g = {m * g:.4g} N needs more "
            f"than {MAX_HOVER_SHARE:.0%} of the rotors' {total:.4g} N: no margin to fly with")


def motor_controls(omega: np.ndarray, k_t: np.ndarray, thrust_max: np.ndarray, cfg: MotorMap,
                   out: np.ndarray) -> None:
    """PX4 ``ActuatorMotors.control`` (12,) from the rotor speed commands of the controller.

    Rotor i's thrust T_i = k_t,i Omega_i^2 as a fraction n_i = T_i / T_max,i in [0, 1] goes to
    output ``cfg.index[i]`` (``normalized_thrust``), or the throttle u_i with
    n_i = f u_i^2 + (1 - f) u_i (``throttle``); unused outputs are NaN (PX4: disarmed/off).

    Args:
        omega: (8,) rotor speed commands Omega_1..8 [rad/s].
        k_t: (8,) thrust coefficients [N/(rad/s)^2] (the controller's rotor model).
        thrust_max: (8,) thrust limits [N].
        cfg: the motor map.
        out: (12,) written, float32 or float64.
    """
    n = np.clip(k_t * omega * omega / thrust_max, 0.0, 1.0)
    if cfg.thrust_model == "throttle":
        f = cfg.thr_mdl_fac
        n = n if f == 0.0 else (np.sqrt((1.0 - f) ** 2 + 4.0 * f * n) - (1.0 - f)) / (2.0 * f)
    out[:] = math.nan
    out[cfg.index] = n


def servo_controls(tilt_rad: float, cfg: ServoMap, out: np.ndarray) -> None:
    """PX4 ``ActuatorServos.control`` (8,): the tilt command a [rad] mapped to [-1, 1].

    u = 2 (a - a_min) / (a_max - a_min) - 1, clipped; the other outputs NaN.
    """
    lo, hi = math.radians(cfg.tilt_min_deg), math.radians(cfg.tilt_max_deg)
    out[:] = math.nan
    out[cfg.index] = min(max(2.0 * (tilt_rad - lo) / (hi - lo) - 1.0, -1.0), 1.0)


def tilt_of_servo(u: float, cfg: ServoMap) -> float:
    """The tilt [rad] a servo output u in [-1, 1] commands (inverse of :func:`servo_controls`)."""
    lo, hi = math.radians(cfg.tilt_min_deg), math.radians(cfg.tilt_max_deg)
    return lo + 0.5 * (u + 1.0) * (hi - lo)


def rotor_speeds(controls: np.ndarray, k_t: np.ndarray, thrust_max: np.ndarray,
                 cfg: MotorMap) -> np.ndarray:
    """Rotor speeds Omega (8,) [rad/s] commanded by ``ActuatorMotors.control`` (12,).

    The inverse of :func:`motor_controls` (NaN outputs are stopped rotors), for a simulated
    vehicle that receives PX4's messages.
    """
    u = np.nan_to_num(np.asarray(controls, dtype=float)[cfg.index], nan=0.0)
    u = np.clip(u, 0.0, 1.0)
    if cfg.thrust_model == "throttle":
        f = cfg.thr_mdl_fac
        u = f * u * u + (1.0 - f) * u
    return np.sqrt(u * thrust_max / k_t)
