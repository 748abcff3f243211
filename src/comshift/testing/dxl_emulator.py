"""A Dynamixel Protocol 2.0 servo (X-series control table) emulated on a pseudo-terminal.

The emulator opens a pseudo-terminal pair (``os.openpty``), puts it in raw mode and serves the
master side from a background thread; :attr:`DxlEmulator.path` (``/dev/pts/N``) is the slave
device, which ``dynamixel_sdk.PortHandler`` opens like a USB serial adapter, so the real SDK code
path (pyserial, packet framing, CRC, byte stuffing, status parsing, timeouts) runs against it.

What it implements (ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0" and the XM430-W350 control table):

- **Packets.** Instruction ``FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H`` and
  status ``FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | PARAM... | CRC_L CRC_H``; LEN counts the
  bytes after itself (instruction or 0x55, error, parameters, CRC) *after* byte stuffing; the CRC
  is CRC-16 with polynomial 0x8005 (MSB first, initial value 0, no reflection, as ROBOTIS defines
  it) over everything from the header to the last parameter byte. Byte stuffing: an ``FD`` is
  inserted after every ``FF FF FD`` in the instruction and parameter bytes, and removed on
  reception.
- **Instructions.** PING (also broadcast), READ, WRITE, REBOOT, SYNC_READ and SYNC_WRITE; anything
  else answers *Instruction Error*. A packet with a bad CRC addressed to this ID answers *CRC
  Error*. Error numbers: 1 result fail, 2 instruction, 3 CRC, 4 data range, 5 data length,
  6 data limit, 7 access; bit 7 (0x80, *Alert*) is set in every status while the Hardware Error
  Status is non-zero.
- **Control table** (addresses and sizes of the X-series, little-endian): Model Number (0, 2),
  Firmware Version (6, 1), ID (7, 1), Baud Rate (8, 1), Return Delay Time (9, 1), Operating Mode
  (11, 1), Velocity Limit (44, 4), Max/Min Position Limit (48/52, 4), Shutdown (63, 1), Torque
  Enable (64, 1), LED (65, 1), Status Return Level (68, 1), Hardware Error Status (70, 1),
  Profile Acceleration (108, 4), Profile Velocity (112, 4), Goal Position (116, 4), Realtime Tick
  (120, 2), Moving (122, 1), Moving Status (123, 1), Present Velocity (128, 4), Present Position
  (132, 4), Present Input Voltage (144, 2), Present Temperature (146, 1). EEPROM (addresses < 64)
  is writable only with torque off (else *Access Error*); read-only fields answer *Access Error*
  to a write. Goal Position is limited to [Min, Max Position Limit] in position mode (3) and to
  +-1,048,575 in extended position mode (4) (*Data Limit Error* beyond).
- **Motor.** While torque is on and the operating mode is position (3) or extended position (4)
  the present position moves toward the goal position at ``min(speed_ticks_s, profile velocity)``
  [ticks/s], where a Profile Velocity of 0 means "no limit" and its unit is 0.229 rev/min;
  acceleration is infinite (a rectangular velocity profile). Moving (122) is 1 while the present
  position has not reached the goal. As on the servo, the present position is reset to within one
  revolution (0..4095) when torque is turned on or the mode is set to position mode (3), and by a
  REBOOT (which also clears the hardware error and turns torque off).
- **Faults for tests** (:meth:`DxlEmulator.set_stall`, :meth:`~DxlEmulator.set_hardware_error`,
  :meth:`~DxlEmulator.set_no_answer`, :meth:`~DxlEmulator.set_corrupt_crc`): the position stops
  following the goal; a hardware error bit (with the servo's Shutdown behaviour: torque off when
  the bit is in Shutdown (63)); no status packets at all (the SDK times out); status packets with
  a wrong CRC.

Not emulated: the Return Delay Time (answers come at once), REG_WRITE/ACTION, BULK_*,
FAST_SYNC_READ, indirect addresses, current/velocity/PWM control, homing offset, the electrical
timing of the baud rate (a pseudo-terminal moves bytes at memory speed whatever its baud rate).

The module is self-contained (standard library only). :meth:`DxlEmulator.stop` closes every file
descriptor and joins the thread; the emulator is also a context manager.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from dataclasses import dataclass
from types import TracebackType

# --- protocol constants ------------------------------------------------------------------------

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
STATUS_INSTRUCTION = 0x55

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83

ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
ERRBIT_ALERT = 0x80

#: Largest LEN field accepted (the SDK's RXPACKET_MAX_LEN).
MAX_LENGTH = 1024

# --- X-series control table ----------------------------------------------------------------------

ADDR_MODEL_NUMBER = 0
ADDR_FIRMWARE_VERSION = 6
ADDR_ID = 7
ADDR_BAUD_RATE = 8
ADDR_RETURN_DELAY_TIME = 9
ADDR_OPERATING_MODE = 11
ADDR_VELOCITY_LIMIT = 44
ADDR_MAX_POSITION_LIMIT = 48
ADDR_MIN_POSITION_LIMIT = 52
ADDR_SHUTDOWN = 63
ADDR_TORQUE_ENABLE = 64
ADDR_LED = 65
ADDR_STATUS_RETURN_LEVEL = 68
ADDR_HARDWARE_ERROR_STATUS = 70
ADDR_PROFILE_ACCELERATION = 108
ADDR_PROFILE_VELOCITY = 112
ADDR_GOAL_POSITION = 116
ADDR_REALTIME_TICK = 120
ADDR_MOVING = 122
ADDR_MOVING_STATUS = 123
ADDR_PRESENT_VELOCITY = 128
ADDR_PRESENT_POSITION = 132
ADDR_PRESENT_INPUT_VOLTAGE = 144
ADDR_PRESENT_TEMPERATURE = 146

#: Control-table size in bytes (up to Present Temperature).
TABLE_SIZE = 147
#: First RAM address; the EEPROM below it is writable only with torque off.
RAM_START = 64
#: Byte ranges [start, end) that a WRITE may touch.
WRITABLE = (
    (7, 10), (10, 14), (20, 28), (31, 40), (44, 56), (63, 64),  # EEPROM
    (64, 66), (68, 69), (76, 92), (98, 120),  # RAM
)
#: Operating modes the X-series accepts (current, velocity, position, extended position,
#: current-based position, PWM).
OPERATING_MODES = (0, 1, 3, 4, 5, 16)
MODE_POSITION = 3
MODE_EXTENDED_POSITION = 4
#: Extended position mode goal range [ticks].
EXTENDED_LIMIT = 1_048_575
#: Unit of Profile Velocity / Velocity Limit / Present Velocity [rev/min].
VELOCITY_UNIT_RPM = 0.229
#: Hardware Error Status bits.
HW_INPUT_VOLTAGE = 0x01
HW_OVERHEATING = 0x04
HW_ENCODER = 0x08
HW_ELECTRICAL_SHOCK = 0x10
HW_OVERLOAD = 0x20

# --- packets -------------------------------------------------------------------------------------


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16 of Protocol 2.0 (polynomial 0x8005, MSB first, initial value 0, not reflected).

    Args:
        data: the bytes from the header up to the last parameter byte (stuffed, as sent).
        crc: the running value, for a CRC computed in pieces.

    Returns:
        The 16-bit CRC; it is sent low byte first.
    """
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte stuffing: an ``FD`` after every ``FF FF FD`` in the instruction and parameters."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows every ``FF FF FD``."""
    out = bytearray()
    i = 0
    while i < len(body):
        b = body[i]
        out.append(b)
        i += 1
        if (b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF
                and i < len(body) and body[i] == 0xFD):
            i += 1
    return bytes(out)


def build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet, or a status packet when ``instruction`` is 0x55.

    Args:
        dxl_id: the servo ID (0..252, 254 broadcast).
        instruction: the instruction byte (0x55 for a status packet).
        params: the parameters, unstuffed (for a status packet: the error byte, then the data).

    Returns:
        The whole packet, header to CRC, byte-stuffed.
    """
    body = stuff(bytes([instruction]) + bytes(params))
    n = len(body) + 2
    head = HEADER + bytes([dxl_id & 0xFF, n & 0xFF, (n >> 8) & 0xFF])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


@dataclass(frozen=True)
class Packet:
    """A received packet, unstuffed.

    Attributes:
        dxl_id: the ID byte.
        instruction: the instruction byte (0x55 for a status packet).
        params: the parameters (for a status packet the error byte first).
        crc_ok: whether the CRC matched.
    """

    dxl_id: int
    instruction: int
    params: bytes
    crc_ok: bool


class PacketParser:
    """Splits a byte stream into Protocol 2.0 packets (finds the header, checks the CRC)."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def __len__(self) -> int:
        return len(self._buf)

    def clear(self) -> None:
        """Drop any partial packet."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet]:
        """Append received bytes and return the complete packets they finish.

        Args:
            data: bytes as read from the line.

        Returns:
            The packets completed, in order; garbage before a header is skipped.
        """
        self._buf += data
        out: list[Packet] = []
        buf = self._buf
        while True:
            i = buf.find(HEADER)
            if i < 0:
                del buf[: max(0, len(buf) - 3)]
                return out
            del buf[:i]
            if len(buf) < 7:
                return out
            n = buf[5] | (buf[6] << 8)
            if n < 3 or n > MAX_LENGTH:
                del buf[:1]
                continue
            total = 7 + n
            if len(buf) < total:
                return out
            raw = bytes(buf[:total])
            del buf[:total]
            crc_ok = crc16(raw[:-2]) == (raw[-2] | (raw[-1] << 8))
            body = unstuff(raw[7:-2])
            out.append(Packet(raw[4], body[0], body[1:], crc_ok))


# --- the servo ------------------------------------------------------------------------------


def _ticks_per_s(velocity_units: int) -> float:
    """Ticks per second of a velocity in 0.229 rev/min units (4096 ticks per revolution)."""
    return velocity_units * VELOCITY_UNIT_RPM / 60.0 * 4096.0


class DxlEmulator:
    """One X-series servo speaking Protocol 2.0 on a pseudo-terminal.

    Args:
        dxl_id: the servo ID (0..252).
        model_number: the Model Number it reports (1020: XM430-W350).
        firmware: the Firmware Version it reports.
        speed_ticks_s: the motor's top speed [ticks/s]; the Profile Velocity limits it further.
        velocity_limit: the Velocity Limit (44) [0.229 rev/min]; 210 is the XM430-W350's default.
        present_ticks: the initial present (and goal) position [ticks].
        baud_index: the Baud Rate (8) register (1: 57600 bps, the factory value; informative only).
        update_period_s: how often the motor model advances when the line is quiet [s].

    Use :meth:`start` (or ``with DxlEmulator() as emu:``), then open :attr:`path` with the SDK.
    """

    def __init__(self, dxl_id: int = 1, *, model_number: int = 1020, firmware: int = 52,
                 speed_ticks_s: float = 4000.0, velocity_limit: int = 210,
                 present_ticks: int = 0, baud_index: int = 1,
                 update_period_s: float = 0.002) -> None:
        if not 0 <= dxl_id <= 252:
            raise ValueError(f"dxl_id: must be in 0..252, got {dxl_id}")
        if speed_ticks_s <= 0:
            raise ValueError(f"speed_ticks_s: must be > 0 ticks/s, got {speed_ticks_s}")
        self.speed_ticks_s = float(speed_ticks_s)
        self.update_period_s = float(update_period_s)
        self._table = bytearray(TABLE_SIZE)
        self._set(ADDR_MODEL_NUMBER, 2, model_number)
        self._set(ADDR_FIRMWARE_VERSION, 1, firmware)
        self._set(ADDR_ID, 1, dxl_id)
        self._set(ADDR_BAUD_RATE, 1, baud_index)
        self._set(ADDR_RETURN_DELAY_TIME, 1, 250)
        self._set(ADDR_OPERATING_MODE, 1, MODE_POSITION)
        self._set(ADDR_VELOCITY_LIMIT, 4, velocity_limit)
        self._set(ADDR_MAX_POSITION_LIMIT, 4, 4095)
        self._set(ADDR_MIN_POSITION_LIMIT, 4, 0)
        self._set(ADDR_SHUTDOWN, 1, HW_OVERHEATING | HW_ELECTRICAL_SHOCK | HW_OVERLOAD)
        self._set(ADDR_STATUS_RETURN_LEVEL, 1, 2)
        self._set(ADDR_PRESENT_INPUT_VOLTAGE, 2, 120)
        self._set(ADDR_PRESENT_TEMPERATURE, 1, 30)
        self._present = float(present_ticks)
        self._set(ADDR_GOAL_POSITION, 4, int(present_ticks), signed=True)
        self._lock = threading.RLock()
        self._stall = False
        self._no_answer = False
        self._corrupt_crc = False
        self._parser = PacketParser()
        self._last_rx = 0.0
        self._t_start = time.monotonic()
        self._t_motor = self._t_start
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._fds: list[int] = []
        self._master = -1
        self._slave = -1
        self._wake_r = -1
        self._wake_w = -1
        self.path = ""
        #: Counters: packets received, answered, with a bad CRC, dropped (no answer fault).
        self.stats = {"received": 0, "answered": 0, "bad_crc": 0, "dropped": 0}
        self.error: BaseException | None = None
        self._sync_motor()

    # --- lifecycle -------------------------------------------------------------------------------

    def start(self) -> DxlEmulator:
        """Open the pseudo-terminal and start serving it.

        Returns:
            The emulator itself; :attr:`path` is then the device to open.
        """
        if self._thread is not None:
            raise RuntimeError("DxlEmulator already started")
        self._master, self._slave = os.openpty()
        self._fds = [self._master, self._slave]
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self._wake_r, self._wake_w = os.pipe()
        self._fds += [self._wake_r, self._wake_w]
        self.path = os.ttyname(self._slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name=f"dxl-emulator-{self.dxl_id}",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread and close every file descriptor; safe to call twice.

        Args:
            timeout_s: how long to wait for the thread [s].
        """
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass
            thread.join(timeout_s)
            if thread.is_alive():  # pragma: no cover - the loop wakes at least every period
                raise RuntimeError(f"DxlEmulator thread did not stop within {timeout_s} s")
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self._fds = []
        self._master = self._slave = self._wake_r = self._wake_w = -1

    @property
    def running(self) -> bool:
        """Whether the serving thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> DxlEmulator:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

    # --- fault injection -------------------------------------------------------------------------

    def set_stall(self, on: bool = True) -> None:
        """Stall the motor: the present position stops following the goal (Moving stays 1)."""
        with self._lock:
            self._advance()
            self._stall = bool(on)

    def set_hardware_error(self, bits: int) -> None:
        """Set the Hardware Error Status (70); torque goes off if a bit is in Shutdown (63).

        Args:
            bits: e.g. 0x20 (overload), 0x04 (overheating); 0 clears the error.
        """
        with self._lock:
            self._advance()
            self._set(ADDR_HARDWARE_ERROR_STATUS, 1, bits & 0xFF)
            if bits & self._get(ADDR_SHUTDOWN, 1):
                self._set(ADDR_TORQUE_ENABLE, 1, 0)

    def set_no_answer(self, on: bool = True) -> None:
        """Receive packets but never answer (the host sees a timeout)."""
        with self._lock:
            self._no_answer = bool(on)

    def set_corrupt_crc(self, on: bool = True) -> None:
        """Answer with a wrong CRC (the host sees a corrupt status packet)."""
        with self._lock:
            self._corrupt_crc = bool(on)

    def clear_faults(self) -> None:
        """Undo every injected fault (the hardware error too)."""
        with self._lock:
            self._advance()
            self._stall = self._no_answer = self._corrupt_crc = False
            self._set(ADDR_HARDWARE_ERROR_STATUS, 1, 0)

    # --- inspection ------------------------------------------------------------------------------

    @property
    def dxl_id(self) -> int:
        """The servo ID (7)."""
        return self._get(ADDR_ID, 1)

    def register(self, address: int, size: int, *, signed: bool = False) -> int:
        """A control-table value, with the motor advanced to now.

        Args:
            address: the control-table address.
            size: 1, 2 or 4 bytes.
            signed: read it as two's complement.

        Returns:
            The value.
        """
        with self._lock:
            self._advance()
            return self._get(address, size, signed=signed)

    def set_register(self, address: int, size: int, value: int) -> None:
        """Set a control-table value directly (no access rules), e.g. to preset a test."""
        with self._lock:
            self._advance()
            if address == ADDR_PRESENT_POSITION:
                self._present = float(value)
            self._set(address, size, value, signed=value < 0)
            self._sync_motor()

    @property
    def present_ticks(self) -> int:
        """Present Position (132) [ticks]."""
        return self.register(ADDR_PRESENT_POSITION, 4, signed=True)

    @property
    def goal_ticks(self) -> int:
        """Goal Position (116) [ticks]."""
        return self.register(ADDR_GOAL_POSITION, 4, signed=True)

    @property
    def torque_enabled(self) -> bool:
        """Torque Enable (64)."""
        return bool(self.register(ADDR_TORQUE_ENABLE, 1))

    @property
    def operating_mode(self) -> int:
        """Operating Mode (11)."""
        return self.register(ADDR_OPERATING_MODE, 1)

    @property
    def profile_velocity(self) -> int:
        """Profile Velocity (112) [0.229 rev/min]."""
        return self.register(ADDR_PROFILE_VELOCITY, 4)

    # --- control table ---------------------------------------------------------------------------

    def _get(self, address: int, size: int, *, signed: bool = False) -> int:
        return int.from_bytes(self._table[address: address + size], "little", signed=signed)

    def _set(self, address: int, size: int, value: int, *, signed: bool = False) -> None:
        if signed or value < 0:
            value &= (1 << (8 * size)) - 1
        self._table[address: address + size] = int(value).to_bytes(size, "little")

    def _speed(self) -> float:
        """The speed the motor moves at now [ticks/s]."""
        limit = self._get(ADDR_VELOCITY_LIMIT, 4)
        pv = self._get(ADDR_PROFILE_VELOCITY, 4)
        v = self.speed_ticks_s
        if limit > 0:
            v = min(v, _ticks_per_s(limit))
        if pv > 0:
            v = min(v, _ticks_per_s(pv))
        return v

    def _advance(self) -> None:
        """Advance the motor model to now (caller holds the lock)."""
        now = time.monotonic()
        dt, self._t_motor = now - self._t_motor, now
        goal = self._get(ADDR_GOAL_POSITION, 4, signed=True)
        active = (self._get(ADDR_TORQUE_ENABLE, 1) == 1
                  and self._get(ADDR_OPERATING_MODE, 1) in (MODE_POSITION, MODE_EXTENDED_POSITION))
        velocity = 0.0
        if active and not self._stall and dt > 0:
            step = self._speed() * dt
            err = goal - self._present
            move = err if abs(err) <= step else (step if err > 0 else -step)
            self._present += move
            velocity = move / dt
        moving = active and abs(goal - self._present) >= 0.5
        self._set(ADDR_MOVING, 1, int(moving))
        self._set(ADDR_MOVING_STATUS, 1, 0 if moving or not active else 0x01)
        units = round(velocity * 60.0 / 4096.0 / VELOCITY_UNIT_RPM)
        self._set(ADDR_PRESENT_VELOCITY, 4, units, signed=True)
        self._sync_motor()
        self._set(ADDR_REALTIME_TICK, 2, int((now - self._t_start) * 1000) % 32768)

    def _sync_motor(self) -> None:
        self._set(ADDR_PRESENT_POSITION, 4, round(self._present), signed=True)

    def _wrap_one_turn(self) -> None:
        """Present position reset to within one revolution (0..4095)."""
        self._present = float(round(self._present) % 4096)
        self._sync_motor()

    # --- serving ---------------------------------------------------------------------------------

    def _serve(self) -> None:
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._master, self._wake_r], [], [],
                                            self.update_period_s)
                if self._wake_r in ready:
                    return
                with self._lock:
                    self._advance()
                    if self._master in ready:
                        try:
                            data = os.read(self._master, 4096)
                        except BlockingIOError:
                            data = b""
                        except OSError:  # slave side gone (EIO): keep waiting
                            data = b""
                            time.sleep(self.update_period_s)
                        now = time.monotonic()
                        if data:
                            if len(self._parser) and now - self._last_rx > 0.1:
                                self._parser.clear()  # a stale partial packet
                            self._last_rx = now
                            for pkt in self._parser.feed(data):
                                self._handle(pkt)
        except BaseException as exc:  # pragma: no cover - reported to the test via .error
            self.error = exc

    def _send(self, dxl_id: int, error: int, data: bytes = b"") -> None:
        if self._get(ADDR_HARDWARE_ERROR_STATUS, 1):
            error |= ERRBIT_ALERT
        pkt = bytearray(build_packet(dxl_id, STATUS_INSTRUCTION, bytes([error]) + data))
        if self._corrupt_crc:
            pkt[-1] ^= 0xFF
        try:
            os.write(self._master, bytes(pkt))
            self.stats["answered"] += 1
        except OSError:  # nobody reading (buffer full or slave closed): a lost answer
            pass

    def _handle(self, pkt: Packet) -> None:
        me = self._get(ADDR_ID, 1)
        if pkt.dxl_id not in (me, BROADCAST_ID):
            return
        self.stats["received"] += 1
        if self._no_answer:
            self.stats["dropped"] += 1
            return
        if not pkt.crc_ok:
            self.stats["bad_crc"] += 1
            if pkt.dxl_id == me:
                self._send(me, ERR_CRC)
            return
        level = self._get(ADDR_STATUS_RETURN_LEVEL, 1)
        unicast = pkt.dxl_id == me
        inst, p = pkt.instruction, pkt.params
        if inst == INST_PING:
            self._send(me, 0, self._table[0:2] + self._table[6:7])
        elif inst == INST_READ:
            if not unicast:
                return
            if len(p) != 4:
                self._reply(level, 1, ERR_DATA_LENGTH)
                return
            addr, n = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
            if n == 0 or addr + n > TABLE_SIZE:
                self._reply(level, 1, ERR_ACCESS)
                return
            self._reply(level, 1, 0, bytes(self._table[addr: addr + n]))
        elif inst == INST_WRITE:
            if len(p) < 3:
                err = ERR_DATA_LENGTH
            else:
                err = self._write(p[0] | (p[1] << 8), p[2:])
            if unicast:
                self._reply(level, 2, err)
        elif inst == INST_REBOOT:
            self._set(ADDR_HARDWARE_ERROR_STATUS, 1, 0)
            self._set(ADDR_TORQUE_ENABLE, 1, 0)
            self._stall = False
            self._wrap_one_turn()
            self._set(ADDR_GOAL_POSITION, 4, round(self._present), signed=True)
            if unicast:
                self._reply(level, 2, 0)
        elif inst == INST_SYNC_WRITE:
            self._sync_write(p)
        elif inst == INST_SYNC_READ:
            if len(p) >= 5 and me in p[4:]:
                addr, n = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
                if n and addr + n <= TABLE_SIZE:
                    self._reply(level, 1, 0, bytes(self._table[addr: addr + n]))
                else:
                    self._reply(level, 1, ERR_ACCESS)
        elif unicast:
            self._reply(level, 2, ERR_INSTRUCTION)

    def _reply(self, level: int, needed: int, error: int, data: bytes = b"") -> None:
        """Answer unless the Status Return Level (68) is below ``needed`` (1: READ, 2: all)."""
        if level >= needed:
            self._send(self._get(ADDR_ID, 1), error, data)

    def _sync_write(self, p: bytes) -> None:
        if len(p) < 4:
            return
        addr, n = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
        me = self._get(ADDR_ID, 1)
        i = 4
        while n and i + 1 + n <= len(p):
            if p[i] == me:
                self._write(addr, p[i + 1: i + 1 + n])
                return
            i += 1 + n

    def _write(self, addr: int, data: bytes) -> int:
        """Apply a WRITE; the error number (0 on success)."""
        end = addr + len(data)
        if end > TABLE_SIZE:
            return ERR_ACCESS
        for a in range(addr, end):
            if not any(lo <= a < hi for lo, hi in WRITABLE):
                return ERR_ACCESS
        torque = self._get(ADDR_TORQUE_ENABLE, 1)
        if addr < RAM_START and torque:
            return ERR_ACCESS
        new = bytearray(self._table)
        new[addr:end] = data

        def touched(a: int, size: int) -> bool:
            return addr < a + size and a < end

        def value(a: int, size: int, signed: bool = False) -> int:
            return int.from_bytes(new[a: a + size], "little", signed=signed)

        mode = value(ADDR_OPERATING_MODE, 1)
        if touched(ADDR_OPERATING_MODE, 1) and mode not in OPERATING_MODES:
            return ERR_DATA_RANGE
        if touched(ADDR_ID, 1) and value(ADDR_ID, 1) > 252:
            return ERR_DATA_RANGE
        if touched(ADDR_TORQUE_ENABLE, 1):
            on = value(ADDR_TORQUE_ENABLE, 1)
            if on > 1:
                return ERR_DATA_RANGE
            hw = self._get(ADDR_HARDWARE_ERROR_STATUS, 1)
            if on and hw & self._get(ADDR_SHUTDOWN, 1):
                return ERR_RESULT_FAIL
        if touched(ADDR_PROFILE_VELOCITY, 4) and not 0 <= value(ADDR_PROFILE_VELOCITY, 4) <= 32767:
            return ERR_DATA_RANGE
        if touched(ADDR_GOAL_POSITION, 4):
            goal = value(ADDR_GOAL_POSITION, 4, signed=True)
            if mode == MODE_POSITION:
                lo, hi = value(ADDR_MIN_POSITION_LIMIT, 4), value(ADDR_MAX_POSITION_LIMIT, 4)
            else:
                lo, hi = -EXTENDED_LIMIT, EXTENDED_LIMIT
            if not lo <= goal <= hi:
                return ERR_DATA_LIMIT
        was_mode = self._get(ADDR_OPERATING_MODE, 1)
        self._table[:] = new
        if touched(ADDR_OPERATING_MODE, 1) and mode == MODE_POSITION and was_mode != mode:
            self._wrap_one_turn()
        if touched(ADDR_TORQUE_ENABLE, 1) and not torque and value(ADDR_TORQUE_ENABLE, 1):
            if mode == MODE_POSITION:
                self._wrap_one_turn()
            self._t_motor = time.monotonic()
        return 0
