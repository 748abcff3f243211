"""The shifting-mass plate as a Dynamixel X-series servo on a lead screw (Protocol 2.0).

The plate rides a lead screw turned by the servo, so its position l [m] (docs/conventions.md:
the plate centre at l >= 0 along +x_B) and the servo position [ticks] are related by::

    l = zero_l_m + (ticks - zero_ticks) * pitch_m_per_rev / ticks_per_rev * direction
    ticks = zero_ticks + round((l - zero_l_m) * ticks_per_rev / pitch_m_per_rev * direction)

(``direction`` is +1 or -1, so dividing by it is multiplying by it). With an X-series servo
(4096 ticks per revolution) and an 8 mm lead, 1 mm of plate is 4096 / 8 = 512 ticks.

:class:`PlateServo` drives it through ``dynamixel_sdk`` (``PortHandler``, ``PacketHandler(2.0)``;
one servo, so no group reads or writes):

- :meth:`~PlateServo.connect`: open the port, ping (and check the model number if one is
  configured), refuse a servo with a hardware error, torque off -> operating mode -> Profile
  Velocity from the plate speed limit -> goal := present -> torque on.
- :meth:`~PlateServo.command`: clamp l to [0, l_max_m] and rate-limit it to ``speed_m_s`` (both
  reported in the returned :class:`PlateCommand` and logged when they start), then write the Goal
  Position. The servo's own Profile Velocity is set to the same speed (rounded up to its
  0.229 rev/min unit), so a jump in the goal is still driven no faster than the plate limit.
- :meth:`~PlateServo.read`: the Present Position as the controller's l [m].
- :meth:`~PlateServo.check`: the named faults (:class:`PlateFault`) the flight supervisor acts
  on ("stop the plate and hold"): stall, out of range, hardware error, communication loss.
- :meth:`~PlateServo.stop`: goal := present position, and later commands are ignored until
  :meth:`~PlateServo.resume`; :meth:`~PlateServo.close`: optional torque off, port closed.

Operating mode. Position mode (3) of the X-series covers one revolution (goal within the
Min/Max Position Limits, 0..4095) and resets the present position to within a revolution at
torque-on, so it can drive a lead screw only if the whole plate travel is under one turn.
Extended position mode (4, +-256 revolutions) is the default here; mode 3 is accepted when the
travel fits in [0, 4095] ticks. In mode 4 the multi-turn count is lost at power-off, so
``zero_ticks`` must be re-established after every power-up (homing is not done here).

Bus time. Every transaction is a request and a status packet (a WRITE of Goal Position 16 + 11
bytes, a READ of Present Position 14 + 15 bytes): about 5 ms per pair at the factory 57600 bps,
0.3 ms at 1 Mbps, plus the servo's Return Delay Time (0.5 ms by default) and the USB adapter's
latency timer. Run the plate loop at a rate the bus allows (e.g. 50 Hz at 57600 bps).

The object is not a thread of its own; its methods are serialised by a lock, so the control loop
and a supervisor thread may share one.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from comshift.errors import ComshiftInputError
from comshift.monitor.supervisor import PlateFault

log = logging.getLogger(__name__)

# X-series control table (addresses) and constants.
ADDR_MODEL_NUMBER = 0
ADDR_FIRMWARE_VERSION = 6
ADDR_OPERATING_MODE = 11
ADDR_VELOCITY_LIMIT = 44
ADDR_MAX_POSITION_LIMIT = 48
ADDR_MIN_POSITION_LIMIT = 52
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR_STATUS = 70
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_MOVING = 122
ADDR_PRESENT_POSITION = 132
MODE_POSITION = 3
MODE_EXTENDED_POSITION = 4
EXTENDED_LIMIT_TICKS = 1_048_575
#: Unit of Profile Velocity and Velocity Limit [rev/min].
VELOCITY_UNIT_RPM = 0.229
ERRBIT_ALERT = 0x80
#: Baud rates the SDK's PortHandler accepts [bit/s].
BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
              1000000, 1152000, 2000000, 2500000, 3000000, 3500000, 4000000)
#: Hardware Error Status (70) bits.
HARDWARE_ERRORS = {0x01: "input voltage", 0x04: "overheating", 0x08: "motor encoder",
                   0x10: "electrical shock", 0x20: "overload"}
#: Protocol 2.0 status error numbers.
STATUS_ERRORS = {1: "result fail", 2: "instruction error", 3: "CRC error", 4: "data range error",
                 5: "data length error", 6: "data limit error", 7: "access error"}

_PREFIX = "plate_servo"


class PlateServoError(RuntimeError):
    """The servo cannot be brought up or driven (one-line message naming the step).

    Attributes:
        kind: ``port`` (the port cannot be opened), ``silent`` (no valid status packet: a
            communication failure), ``refused`` (the servo answered, and the answer rules it
            out: model, hardware error, a setting); only the first two are tried again.
    """

    def __init__(self, message: str, kind: str = "refused") -> None:
        super().__init__(message)
        self.kind = kind


#: Pydantic's words for a bound, as the project's messages write it.
_BOUNDS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def _input_error(exc: ValidationError, where: str) -> ComshiftInputError:
    """One line for the first error (an unknown key first): ``where.field: rule, got value``."""
    from comshift.params.load import short_repr
    from comshift.text import printable

    err = min(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    name, ctx = printable(".".join(map(str, err["loc"]))), err.get("ctx") or {}
    fields = PlateServoConfig.model_fields
    if err["type"] == "extra_forbidden":
        return ComshiftInputError(f"{where}: unknown key '{name}' (keys: {', '.join(fields)})")
    if err["type"] == "missing":
        return ComshiftInputError(f"{where}.{name}: missing: {fields[name].description}")
    msg = err["msg"].removeprefix("Value error, ").replace("Input should be", "must be")
    if not name:  # a rule across fields (:meth:`PlateServoConfig._fits`): "field: rule, got v"
        return ComshiftInputError(f"{where}.{msg}")
    bound = [f"{op} {v:g}" if isinstance(v := ctx[k], float) else f"{op} {v}"
             for k, op in _BOUNDS.items() if k in ctx]
    rule = f"must be {bound[0]}" if bound else msg
    return ComshiftInputError(f"{where}.{name}: {rule}, got {short_repr(err['input'])}")


def _no_bool(v: Any) -> Any:
    if isinstance(v, bool):  # Literal[1, -1] takes True for 1
        raise ValueError("must be 1 or -1")
    return v


_Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class PlateServoConfig(BaseModel):
    """The plate servo and its lead screw (a flight configuration's ``plate``).

    Besides each field's rule: ``tolerance_m`` below ``l_max_m``; ``speed_m_s * stall_time_s``
    above ``tolerance_m`` (a plate moving at the speed limit is never taken for a stalled one);
    the range [0, l_max_m] within the operating mode's ticks; ``speed_m_s`` within the servo's
    Profile Velocity (32767). Invalid values raise :class:`ComshiftInputError` (one line).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    port: Annotated[str, Field(min_length=1, description="the serial device path (e.g. "
                               "/dev/ttyUSB0; /dev/pts/N for the emulator)")]
    baud: Annotated[Literal[BAUD_RATES], Field(  # type: ignore[valid-type]
        description="the bus baud rate (57600: the X-series factory setting)")] = 57600
    id: Annotated[int, Field(ge=0, le=252, description="the servo ID (1 from the factory)")] = 1
    pitch_m_per_rev: Annotated[_Positive, Field(
        description="the lead-screw lead: plate travel per servo revolution")] = 0.008
    ticks_per_rev: Annotated[int, Field(
        gt=0, description="servo ticks per revolution (4096 for the X-series)")] = 4096
    zero_ticks: Annotated[int, Field(ge=-EXTENDED_LIMIT_TICKS, le=EXTENDED_LIMIT_TICKS,
                                     description="the servo position at l = zero_l_m")] = 0
    direction: Annotated[Literal[1, -1], BeforeValidator(_no_bool), Field(
        description="+1 if increasing ticks move the plate toward +x_B, else -1")] = 1
    l_max_m: Annotated[_Positive, Field(description="the plate's upper range limit: the range "
                                        "is [0, l_max_m] (0.18: the paper's tested limit)")] = 0.18
    speed_m_s: Annotated[_Positive, Field(
        description="the plate speed limit (0.001: the paper), also the servo's Profile "
        "Velocity")] = 0.001
    tolerance_m: Annotated[_Positive, Field(
        description="how far the plate may be from its command or outside its range before "
        "it counts as a fault")] = 0.002
    stall_time_s: Annotated[_Positive, Field(
        description="how long the plate may fail to follow its command before a stall "
        "(speed_m_s * stall_time_s must exceed tolerance_m)")] = 3.0
    timeout_s: Annotated[_Positive, Field(
        description="how long without a valid status packet before communication loss")] = 0.2
    zero_l_m: Annotated[float, Field(allow_inf_nan=False,
                                     description="the plate position at zero_ticks")] = 0.0
    operating_mode: Annotated[Literal[3, 4], Field(
        description="4: extended position (multi-turn; zero_ticks is lost at power-off), 3: "
        "position (one turn: the range must fit ticks 0..4095)")] = MODE_EXTENDED_POSITION
    model_number: Annotated[int | None, Field(
        ge=0, le=0xFFFF, description="the Model Number the servo must report (e.g. 1020: "
        "XM430-W350); null: any servo that answers the ping")] = None
    torque_off_on_close: Annotated[bool, Field(
        description="turn torque off when the servo is closed")] = False
    connect_timeout_s: Annotated[_Positive, Field(
        description="how long connecting keeps trying while the port is not there or the "
        "servo does not answer (an emulator or adapter up late) before it gives up")] = 5.0

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _input_error(exc, _PREFIX) from None

    @model_validator(mode="after")
    def _fits(self) -> PlateServoConfig:
        def fail(name: str, rule: str) -> ValueError:
            return ValueError(f"{name}: {rule}, got {getattr(self, name)!r}")

        if self.tolerance_m >= self.l_max_m:
            raise fail("tolerance_m", f"must be below l_max_m = {self.l_max_m} m")
        if self.speed_m_s * self.stall_time_s <= self.tolerance_m:
            raise fail("stall_time_s", "must exceed tolerance_m / speed_m_s = "
                       f"{self.tolerance_m / self.speed_m_s:g} s")
        try:
            ends = sorted((self.ticks_of(0.0), self.ticks_of(self.l_max_m)))
        except (OverflowError, ZeroDivisionError):  # more ticks than a float holds
            ends = [-math.inf, math.inf]
        mode4 = self.operating_mode == MODE_EXTENDED_POSITION
        lo, hi = (-EXTENDED_LIMIT_TICKS, EXTENDED_LIMIT_TICKS) if mode4 else (0, 4095)
        if ends[0] < lo or ends[1] > hi:
            raise fail("l_max_m" if mode4 else "operating_mode", f"the range [0, l_max_m] is "
                       f"ticks {ends[0]}..{ends[1]}, outside mode {self.operating_mode}'s "
                       f"{lo}..{hi}")
        pv = self.profile_velocity if self.speed_m_s / self.pitch_m_per_rev < 1e300 else math.inf
        if pv > 32767:
            raise fail("speed_m_s", f"needs Profile Velocity {pv} > 32767 (0.229 rev/min units)")
        return self

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = _PREFIX) -> PlateServoConfig:
        """Validate a parsed YAML/JSON mapping (``where``: the key path its messages name).

        Raises:
            ComshiftInputError: one line naming the field (an unknown key, a broken rule).
        """
        if not isinstance(data, Mapping):
            raise ComshiftInputError(f"{where}: must be a mapping, got {type(data).__name__}")
        try:
            return cls(**{str(k): v for k, v in data.items()})
        except ComshiftInputError as exc:
            raise ComshiftInputError(str(exc).replace(_PREFIX, where, 1)) from None

    @property
    def m_per_tick(self) -> float:
        """Plate travel per servo tick [m] (unsigned)."""
        return self.pitch_m_per_rev / self.ticks_per_rev

    def ticks_of(self, l_m: float) -> int:
        """The servo position [ticks] of plate position ``l_m`` [m] (module docstring)."""
        return self.zero_ticks + round((l_m - self.zero_l_m) / self.m_per_tick * self.direction)

    def l_of(self, ticks: int) -> float:
        """The plate position [m] of servo position ``ticks`` (module docstring)."""
        return self.zero_l_m + (ticks - self.zero_ticks) * self.m_per_tick * self.direction

    @property
    def profile_velocity(self) -> int:
        """The servo's Profile Velocity for ``speed_m_s`` [0.229 rev/min], rounded up (>= 1)."""
        rpm = self.speed_m_s / self.pitch_m_per_rev * 60.0
        return max(1, math.ceil(rpm / VELOCITY_UNIT_RPM - 1e-9))


@dataclass(frozen=True)
class PlateInfo:
    """What :meth:`PlateServo.connect` found.

    Attributes:
        model_number: the servo's Model Number (e.g. 1020: XM430-W350).
        firmware: its Firmware Version.
        l_m: the plate position at connection [m].
        ticks: the servo position at connection [ticks].
        profile_velocity: the Profile Velocity written [0.229 rev/min].
    """

    model_number: int
    firmware: int
    l_m: float
    ticks: int
    profile_velocity: int


@dataclass(frozen=True)
class PlateCommand:
    """The outcome of one :meth:`PlateServo.command`.

    Attributes:
        requested_m: the l asked for [m].
        target_m: after the range clamp to [0, l_max_m] [m].
        sent_m: after the rate limit, the l written as Goal Position [m].
        ticks: the Goal Position written [ticks].
        range_clamped: the request was outside [0, l_max_m].
        rate_limited: the step to the target exceeded ``speed_m_s`` times the time since the
            last command.
        ok: the servo acknowledged the write without an error (also True while held).
        held: the plate is held (:meth:`PlateServo.stop`): nothing was written.
        error: the SDK's message when ``ok`` is False, else "".
    """

    requested_m: float
    target_m: float
    sent_m: float
    ticks: int
    range_clamped: bool
    rate_limited: bool
    ok: bool
    held: bool = False
    error: str = ""

    @property
    def clamped(self) -> bool:
        """Either limit changed the command."""
        return self.range_clamped or self.rate_limited


@dataclass(frozen=True)
class PlateCheck:
    """The outcome of one :meth:`PlateServo.check`.

    Attributes:
        faults: the faults present now (empty when healthy).
        details: one line per fault, naming its cause.
        l_m: the last valid present position [m].
        l_cmd_m: the last Goal Position written [m].
        t: the monotonic time of the check [s].
    """

    faults: frozenset[PlateFault]
    details: dict[PlateFault, str] = field(default_factory=dict)
    l_m: float = math.nan
    l_cmd_m: float = math.nan
    t: float = 0.0

    @property
    def ok(self) -> bool:
        """No fault."""
        return not self.faults


def _signed32(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


class PlateServo:
    """The plate node's core: one Dynamixel X-series servo driving the plate's lead screw.

    Args:
        config: the servo and lead-screw configuration.
        clock: the monotonic clock [s] (injectable for tests).

    Call :meth:`connect` first; the object is also a context manager (connect, close).
    """

    def __init__(self, config: PlateServoConfig, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self._clock = clock
        self._lock = threading.RLock()
        self._port: Any = None
        self._ph: Any = None
        self._sdk: Any = None
        self.info: PlateInfo | None = None
        #: Handshakes :meth:`connect` needed (1: the first answered).
        self.connect_tries = 0
        self.held = False
        self.last_command: PlateCommand | None = None
        #: Counters: commands range-clamped, rate-limited; transactions failed.
        self.counts = {"range_clamped": 0, "rate_limited": 0, "comm_failures": 0}
        self._l = math.nan
        self._l_cmd = math.nan
        self._t_cmd = 0.0
        self._t_ok = 0.0
        self._last_fail = ""
        self._failing = False
        self._alert = False
        self._hw_bits = 0
        self._stall_ref = (0.0, math.nan)
        self._was_range_clamped: float | None = None
        self._was_rate_limited = False

    # --- bring-up ---------------------------------------------------------------------------------

    def connect(self, *, sleep: Callable[[float], None] = time.sleep) -> PlateInfo:
        """Open the port and bring the servo up in position mode, holding where it is.

        The handshake is tried again, from opening the port, while the port is not there or
        the servo does not answer, for ``connect_timeout_s`` (0.1 s, then up to 0.5 s apart);
        a servo that answers and is ruled out (model, hardware error, a setting) is not.

        Returns:
            What was found (model, firmware, position).

        Raises:
            PlateServoError: the port cannot be opened (nothing there: one line saying so), the
                servo does not answer (a dead bus: one line saying the port opened), has the
                wrong model, reports a hardware error, refuses a setting, or cannot reach the
                plate speed.
        """
        cfg = self.config
        clock = time.monotonic  # real time (the injected clock may stand still in tests)
        t0 = clock()
        tries, opened, answered = 0, False, False
        while True:
            tries += 1
            try:
                info = self._connect_once()
            except PlateServoError as exc:
                opened = opened or exc.kind != "port"
                # silent after the ping: the servo is there, its answers came too late or broke
                answered = answered or (exc.kind == "silent" and ": ping: " not in str(exc))
                waited = clock() - t0
                if exc.kind == "refused" or waited >= cfg.connect_timeout_s:
                    if exc.kind == "refused":
                        raise
                    why = ("the servo answered, then stopped answering mid-handshake (a busy "
                           "machine, a loose cable or noise: raise plate.connect_timeout_s or "
                           "plate.timeout_s)" if answered else
                           "the port opened but no servo answered: a dead bus (power, wiring, "
                           "baud rate or ID)" if opened else
                           "nothing there (not plugged in, or the emulator not started)")
                    raise PlateServoError(f"{exc} [{tries} tries over {waited:.1f} s: {why}]",
                                          exc.kind) from None
                sleep(min(0.5, 0.1 * tries))
                continue
            if tries > 1:
                log.warning("plate servo ID %d on %s: answered at try %d, after %.1f s",
                            cfg.id, cfg.port, tries, clock() - t0)
            self.connect_tries = tries
            return info

    def _connect_once(self) -> PlateInfo:
        """One handshake (:meth:`connect`)."""
        import dynamixel_sdk as sdk

        cfg = self.config
        with self._lock:
            if self._port is not None:
                raise PlateServoError(f"plate servo: already connected on {cfg.port}")
            self._sdk = sdk
            port = sdk.PortHandler(cfg.port)
            where = f"plate servo ID {cfg.id} on {cfg.port} at {cfg.baud} bit/s"
            try:
                if not port.setBaudRate(cfg.baud):  # opens the port at that rate
                    raise PlateServoError(f"{where}: cannot open the port", "port")
            except PlateServoError:
                raise
            except Exception as exc:
                raise PlateServoError(f"{where}: cannot open the port ({exc})", "port") from None
            self._port, self._ph = port, sdk.PacketHandler(2.0)
            try:
                self.info = self._bring_up(where)
            except BaseException:
                self._close_port()
                raise
            log.info("%s: model %d, firmware %d, l = %.4f m, profile velocity %d",
                     where, self.info.model_number, self.info.firmware, self.info.l_m,
                     self.info.profile_velocity)
            return self.info

    def _must(self, where: str, what: str, fn: str, *args: int) -> int:
        """One SDK transaction that must succeed; the value read (0 for a write)."""
        out = self._txrx(fn, *args)
        if out is None:
            raise PlateServoError(f"{where}: {what}: {self._last_fail}", "silent")
        value, error = out
        if error & 0x7F:
            raise PlateServoError(f"{where}: {what}: the servo answered "
                                  f"{STATUS_ERRORS.get(error & 0x7F, f'error {error & 0x7F}')}")
        return value

    def _bring_up(self, where: str) -> PlateInfo:
        cfg = self.config
        model = self._must(where, "ping", "ping")
        if cfg.model_number is not None and model != cfg.model_number:
            raise PlateServoError(f"{where}: model number {model}, expected {cfg.model_number}")
        firmware = self._must(where, "read firmware", "read1ByteTxRx", ADDR_FIRMWARE_VERSION)
        hw = self._must(where, "read hardware error status", "read1ByteTxRx",
                        ADDR_HARDWARE_ERROR_STATUS)
        if hw:
            raise PlateServoError(f"{where}: hardware error {_hw_text(hw)}; reboot the servo")
        self._must(where, "torque off", "write1ByteTxRx", ADDR_TORQUE_ENABLE, 0)
        self._must(where, "set operating mode", "write1ByteTxRx", ADDR_OPERATING_MODE,
                   cfg.operating_mode)
        mode = self._must(where, "read operating mode", "read1ByteTxRx", ADDR_OPERATING_MODE)
        if mode != cfg.operating_mode:
            raise PlateServoError(f"{where}: operating mode reads {mode} after writing "
                                  f"{cfg.operating_mode}")
        limit = self._must(where, "read velocity limit", "read4ByteTxRx", ADDR_VELOCITY_LIMIT)
        pv = cfg.profile_velocity
        if limit and pv > limit:
            raise PlateServoError(
                f"{where}: speed_m_s = {cfg.speed_m_s} m/s needs Profile Velocity {pv} "
                f"(0.229 rev/min) above the servo's Velocity Limit {limit}")
        self._must(where, "set profile velocity", "write4ByteTxRx", ADDR_PROFILE_VELOCITY, pv)
        if cfg.operating_mode == MODE_POSITION:
            lo = self._must(where, "read min position limit", "read4ByteTxRx",
                            ADDR_MIN_POSITION_LIMIT)
            hi = self._must(where, "read max position limit", "read4ByteTxRx",
                            ADDR_MAX_POSITION_LIMIT)
            ends = sorted((cfg.ticks_of(0.0), cfg.ticks_of(cfg.l_max_m)))
            if ends[0] < lo or ends[1] > hi:
                raise PlateServoError(f"{where}: plate range ticks {ends[0]}..{ends[1]} outside "
                                      f"the servo's position limits {lo}..{hi}")
        ticks = _signed32(self._must(where, "read present position", "read4ByteTxRx",
                                     ADDR_PRESENT_POSITION))
        self._must(where, "hold (goal := present)", "write4ByteTxRx", ADDR_GOAL_POSITION,
                   ticks & 0xFFFFFFFF)
        self._must(where, "torque on", "write1ByteTxRx", ADDR_TORQUE_ENABLE, 1)
        if cfg.operating_mode == MODE_POSITION:  # torque-on resets to within one turn
            ticks = _signed32(self._must(where, "read present position", "read4ByteTxRx",
                                         ADDR_PRESENT_POSITION))
        now = self._clock()
        self._l = self._l_cmd = cfg.l_of(ticks)
        self._t_cmd = self._t_ok = now
        self._stall_ref = (now, self._l)
        self.held = False
        if not -cfg.tolerance_m <= self._l <= cfg.l_max_m + cfg.tolerance_m:
            log.warning("%s: plate at l = %.4f m, outside [0, %g] m", where, self._l, cfg.l_max_m)
        return PlateInfo(model, firmware, self._l, ticks, pv)

    # --- transactions -----------------------------------------------------------------------------

    def _txrx(self, fn: str, *args: int) -> tuple[int, int] | None:
        """One SDK call; (value, status error byte), or None on a communication failure."""
        sdk, port = self._sdk, self._port
        if port is None:
            self._comm_failed("not connected")
            return None
        try:
            out = getattr(self._ph, fn)(port, self.config.id, *args)
        except Exception as exc:  # serial errors; a stale packet of the wrong size
            port.is_using = False
            self._comm_failed(f"{type(exc).__name__}: {exc}")
            return None
        if len(out) == 3:
            value, result, error = out
        else:
            (result, error), value = out, 0
        if result != sdk.COMM_SUCCESS:
            self._comm_failed(self._ph.getTxRxResult(result))
            return None
        self._t_ok = self._clock()
        self._failing = False
        self._alert = bool(error & ERRBIT_ALERT)
        return value, error

    def _comm_failed(self, why: str) -> None:
        self.counts["comm_failures"] += 1
        if not self._failing:
            log.warning("plate servo ID %d: communication failure: %s", self.config.id, why)
        self._failing = True
        self._last_fail = why

    # --- the node's interface ---------------------------------------------------------------------

    def command(self, l_m: float, now: float | None = None) -> PlateCommand:
        """Command the plate toward ``l_m``, clamped to the range and rate-limited.

        Args:
            l_m: the plate position wanted [m].
            now: the monotonic time of the command [s] (default: the clock).

        Returns:
            What was requested, clamped, written and acknowledged; also kept as
            :attr:`last_command`. A non-finite ``l_m`` holds the last command (``ok`` False).
        """
        cfg = self.config
        with self._lock:
            now = self._clock() if now is None else now
            if self.held or self._port is None:
                why = "held" if self.held else "not connected"
                cmd = PlateCommand(l_m, self._l_cmd, self._l_cmd, cfg.ticks_of(self._l_cmd)
                                   if math.isfinite(self._l_cmd) else 0, False, False,
                                   ok=self.held, held=self.held, error="" if self.held else why)
                self.last_command = cmd
                return cmd
            if not math.isfinite(l_m):
                log.error("plate servo: non-finite command %r ignored; holding %.4f m", l_m,
                          self._l_cmd)
                cmd = PlateCommand(l_m, self._l_cmd, self._l_cmd, cfg.ticks_of(self._l_cmd),
                                   False, False, ok=False, error="non-finite command")
                self.last_command = cmd
                return cmd
            target = min(max(l_m, 0.0), cfg.l_max_m)
            range_clamped = target != l_m
            step = cfg.speed_m_s * max(0.0, now - self._t_cmd)
            delta = target - self._l_cmd
            sent = self._l_cmd + min(max(delta, -step), step)
            rate_limited = abs(delta) > step
            ticks = cfg.ticks_of(sent)
            out = self._txrx("write4ByteTxRx", ADDR_GOAL_POSITION, ticks & 0xFFFFFFFF)
            ok = out is not None and not out[1] & 0x7F
            error = ""
            if out is None:
                error = self._last_fail
            elif out[1] & 0x7F:
                error = STATUS_ERRORS.get(out[1] & 0x7F, f"error {out[1] & 0x7F}")
                log.warning("plate servo: goal %d ticks refused: %s", ticks, error)
            if ok:
                self._l_cmd, self._t_cmd = sent, now
            self._note_clamps(l_m, target, range_clamped, rate_limited)
            cmd = PlateCommand(l_m, target, sent, ticks, range_clamped, rate_limited, ok,
                               error=error)
            self.last_command = cmd
            return cmd

    def _note_clamps(self, l_m: float, target: float, range_clamped: bool,
                     rate_limited: bool) -> None:
        """Count the clamps and log when each begins and ends (not every cycle)."""
        if range_clamped:
            self.counts["range_clamped"] += 1
            if self._was_range_clamped != target:  # a clamp begins, or moves to the other end
                log.warning("plate command %.4f m clamped to %.4f m (range [0, %g] m)", l_m,
                            target, self.config.l_max_m)
        elif self._was_range_clamped is not None:
            log.info("plate command back inside the range")
        if rate_limited:
            self.counts["rate_limited"] += 1
            if not self._was_rate_limited:
                log.info("plate command rate-limited to %g m/s", self.config.speed_m_s)
        elif self._was_rate_limited:
            log.info("plate command no longer rate-limited")
        self._was_range_clamped = target if range_clamped else None
        self._was_rate_limited = rate_limited

    def read(self) -> float:
        """The present position as the controller's l [m].

        Returns:
            The plate position [m]; on a communication failure the last valid one (the failure
            is counted and :meth:`check` reports it once it lasts ``timeout_s``).
        """
        with self._lock:
            out = self._txrx("read4ByteTxRx", ADDR_PRESENT_POSITION)
            if out is not None:
                self._l = self.config.l_of(_signed32(out[0]))
            return self._l

    @property
    def l_m(self) -> float:
        """The last valid present position [m] (no transaction)."""
        return self._l

    @property
    def l_cmd_m(self) -> float:
        """The last Goal Position written [m]."""
        return self._l_cmd

    def check(self, now: float | None = None, *, read: bool = True) -> PlateCheck:
        """The faults present now.

        Args:
            now: the monotonic time [s] (default: the clock).
            read: read the present position first (one transaction); False uses the last
                :meth:`read` or :meth:`command` status.

        Returns:
            The faults with a line each naming the cause. STALL: farther than ``tolerance_m``
            from the last command and not ``tolerance_m`` closer to it for ``stall_time_s``;
            OUT_OF_RANGE: outside [-tolerance_m, l_max_m + tolerance_m]; HARDWARE_ERROR: the
            Alert bit, with the Hardware Error Status decoded; COMM_LOSS: no valid status packet
            for ``timeout_s``.
        """
        cfg = self.config
        with self._lock:
            if read:
                self.read()
            now = self._clock() if now is None else now
            faults: dict[PlateFault, str] = {}
            silent = now - self._t_ok
            if self._port is None:
                faults[PlateFault.COMM_LOSS] = "plate servo not connected"
            elif self._failing and silent > cfg.timeout_s:
                faults[PlateFault.COMM_LOSS] = (f"no valid status packet for {silent:.3f} s "
                                                f"(> {cfg.timeout_s} s): {self._last_fail}")
            if self._alert and self._port is not None:
                out = self._txrx("read1ByteTxRx", ADDR_HARDWARE_ERROR_STATUS)
                if out is not None:
                    self._hw_bits = out[0]
                    self._alert = bool(out[1] & ERRBIT_ALERT)
                bits = self._hw_bits
                faults[PlateFault.HARDWARE_ERROR] = (
                    f"hardware error status 0x{bits:02x} ({_hw_text(bits)})" if bits
                    else "alert bit set (hardware error status unread)")
            l_now = self._l
            if not -cfg.tolerance_m <= l_now <= cfg.l_max_m + cfg.tolerance_m:
                faults[PlateFault.OUT_OF_RANGE] = (f"plate at {l_now:.4f} m, outside "
                                                   f"[0, {cfg.l_max_m}] m")
            stall = self._stall(now, l_now)
            if stall:
                faults[PlateFault.STALL] = stall
            if faults:
                log.debug("plate check: %s", "; ".join(faults.values()))
            return PlateCheck(frozenset(faults), faults, l_now, self._l_cmd, now)

    def _stall(self, now: float, l_now: float) -> str:
        """The stall line, or "" (and the following window moved on)."""
        cfg = self.config
        if self._failing or not math.isfinite(l_now):
            return ""
        err = self._l_cmd - l_now
        t_ref, l_ref = self._stall_ref
        if abs(err) <= cfg.tolerance_m or not math.isfinite(l_ref):
            self._stall_ref = (now, l_now)
            return ""
        progress = (l_now - l_ref) * math.copysign(1.0, err)
        if progress >= cfg.tolerance_m:
            self._stall_ref = (now, l_now)
            return ""
        if now - t_ref > cfg.stall_time_s:
            return (f"plate at {l_now:.4f} m, {abs(err) * 1e3:.1f} mm from its command "
                    f"{self._l_cmd:.4f} m, not following for {now - t_ref:.2f} s "
                    f"(> {cfg.stall_time_s} s)")
        return ""

    def stop(self) -> float:
        """Stop and hold: goal := present position; later commands are ignored until resume.

        Returns:
            The plate position held [m] (the last valid one if the read fails).
        """
        with self._lock:
            self.held = True
            l_now = self.read()
            if self._port is not None and math.isfinite(l_now):
                ticks = self.config.ticks_of(l_now)
                out = self._txrx("write4ByteTxRx", ADDR_GOAL_POSITION, ticks & 0xFFFFFFFF)
                if out is not None and not out[1] & 0x7F:
                    self._l_cmd = l_now
                    self._t_cmd = self._clock()
                    self._stall_ref = (self._t_cmd, l_now)
                log.warning("plate stopped and held at %.4f m%s", l_now,
                            "" if out is not None else f" (write failed: {self._last_fail})")
            return l_now

    def resume(self) -> None:
        """Accept commands again after :meth:`stop`, rate-limited from the present position."""
        with self._lock:
            self.held = False
            self._l_cmd = self.read()
            self._t_cmd = self._clock()
            self._stall_ref = (self._t_cmd, self._l_cmd)

    def close(self, torque_off: bool | None = None) -> None:
        """Close the port; safe to call twice.

        Args:
            torque_off: turn torque off first (default: ``config.torque_off_on_close``).
        """
        with self._lock:
            if self._port is None:
                return
            if self.config.torque_off_on_close if torque_off is None else torque_off:
                self._txrx("write1ByteTxRx", ADDR_TORQUE_ENABLE, 0)
            self._close_port()

    def _close_port(self) -> None:
        port, self._port = self._port, None
        try:
            port.closePort()
        except Exception as exc:  # already gone
            log.debug("plate servo: closing the port: %s", exc)

    def __enter__(self) -> PlateServo:
        self.connect()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _hw_text(bits: int) -> str:
    names = [name for bit, name in HARDWARE_ERRORS.items() if bits & bit]
    return ", ".join(names) or f"0x{bits:02x}"
