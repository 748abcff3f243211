"""The plate node against a Protocol 2.0 servo emulator on a pseudo-terminal.

The SDK (``dynamixel_sdk``: pyserial, framing, CRC, stuffing, timeouts) runs unchanged: the
emulator serves the master side of a pty and the SDK opens its ``/dev/pts/N``. Every test is
bounded: loops poll against a deadline, and a SIGALRM watchdog fails a test that runs past
``WATCHDOG_S``.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time

import pytest

sdk = pytest.importorskip("dynamixel_sdk")

from comshift.errors import ComshiftInputError  # noqa: E402
from comshift.flight.plate import (  # noqa: E402
    PlateFault,
    PlateServo,
    PlateServoConfig,
    PlateServoError,
)
from comshift.testing import dxl_emulator as dx  # noqa: E402

WATCHDOG_S = 10
PITCH = 0.008  # m/rev: 1 mm of plate = 4096 / 8 = 512 ticks
#: A fast plate for the tests (the paper's 1 mm/s would take 50 s for 5 cm): 0.1 m/s at 8 mm/rev
#: is 750 rev/min, Profile Velocity 3276; the emulated servo's Velocity Limit is raised to allow it.
SPEED = 0.1
STALL_TIME = 0.3
TIMEOUT = 0.1


@pytest.fixture(autouse=True)
def watchdog():
    def fire(signum, frame):
        raise TimeoutError(f"test ran past the {WATCHDOG_S} s watchdog")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(WATCHDOG_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture
def emu():
    e = dx.DxlEmulator(dxl_id=1, velocity_limit=4000, speed_ticks_s=1e6).start()
    try:
        yield e
    finally:
        e.stop()
        assert e.error is None, e.error


def config(path: str, **kw) -> PlateServoConfig:
    base = dict(port=path, baud=57600, id=1, pitch_m_per_rev=PITCH, ticks_per_rev=4096,
                zero_ticks=0, direction=1, l_max_m=0.18, speed_m_s=SPEED, tolerance_m=0.001,
                stall_time_s=STALL_TIME, timeout_s=TIMEOUT, connect_timeout_s=5.0)
    base.update(kw)
    return PlateServoConfig(**base)


@pytest.fixture
def plate(emu):
    p = PlateServo(config(emu.path))
    p.connect()
    try:
        yield p
    finally:
        p.close()


def drive(plate: PlateServo, l_m: float, until, limit_s: float = 3.0, period_s: float = 0.005):
    """Command ``l_m`` every ``period_s`` and check, until ``until(check)`` or ``limit_s``."""
    t0 = time.monotonic()
    checks = []
    while time.monotonic() - t0 < limit_s:
        plate.command(l_m)
        c = plate.check()
        checks.append(c)
        if until(c):
            return time.monotonic() - t0, checks
        time.sleep(period_s)
    return None, checks


# --- protocol ------------------------------------------------------------------------------------


def test_crc_matches_the_emanual_ping_example():
    # e-manual, Protocol 2.0, "Ping" example: ID 1, instruction and the XM430-W210's status.
    instruction = bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
    assert dx.crc16(instruction[:-2]) == 0x4E19
    assert dx.build_packet(1, dx.INST_PING) == instruction
    status = bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
    assert dx.build_packet(1, dx.STATUS_INSTRUCTION, bytes([0x00, 0x06, 0x04, 0x26])) == status
    # and the SDK's own CRC agrees
    ph = sdk.PacketHandler(2.0)
    assert ph.updateCRC(0, list(status[:-2]), len(status) - 2) == 0x5D65


def test_byte_stuffing_matches_the_sdk():
    params = bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x01])  # WRITE 116 with FF FF FD in the data
    pkt = dx.build_packet(1, dx.INST_WRITE, params)
    assert pkt[7:-2] == bytes([0x03, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x01])
    ph = sdk.PacketHandler(2.0)
    tx = [0] * 7 + [dx.INST_WRITE, *params, 0, 0]
    tx[5], tx[6] = len(params) + 3, 0
    stuffed = ph.addStuffing(tx)
    assert bytes(stuffed[7:-2]) == pkt[7:-2] and stuffed[5] == pkt[5]
    (parsed,) = dx.PacketParser().feed(b"\x00\xff" + pkt)  # leading garbage skipped
    assert parsed.crc_ok and parsed.instruction == dx.INST_WRITE and parsed.params == params


def test_emulator_answers_the_sdk(emu, monkeypatch):
    # the SDK waits 2 x its 16 ms latency timer for an answer: a busy machine's emulator
    # thread may take longer (this test is about the protocol, not the timing)
    monkeypatch.setattr("dynamixel_sdk.port_handler.LATENCY_TIMER", 250)
    port = sdk.PortHandler(emu.path)
    assert port.setBaudRate(57600)
    ph = sdk.PacketHandler(2.0)
    try:
        assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT  # nobody there
        assert ph.read1ByteTxRx(port, 1, dx.ADDR_OPERATING_MODE) == (3, sdk.COMM_SUCCESS, 0)
        # read-only field, EEPROM with torque on, bad goal in position mode, unknown instruction
        assert ph.write2ByteTxRx(port, 1, dx.ADDR_MODEL_NUMBER, 7) == (sdk.COMM_SUCCESS, 7)
        assert ph.write1ByteTxRx(port, 1, dx.ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 1, dx.ADDR_OPERATING_MODE, 4) == (sdk.COMM_SUCCESS, 7)
        assert ph.write4ByteTxRx(port, 1, dx.ADDR_GOAL_POSITION, 5000) == (sdk.COMM_SUCCESS, 6)
        assert ph.factoryReset(port, 1, 0xFF) == (sdk.COMM_SUCCESS, 2)
        # SYNC_WRITE / SYNC_READ through the SDK's group classes
        gw = sdk.GroupSyncWrite(port, ph, dx.ADDR_GOAL_POSITION, 4)
        assert gw.addParam(1, list((1234).to_bytes(4, "little")))
        assert gw.txPacket() == sdk.COMM_SUCCESS
        gr = sdk.GroupSyncRead(port, ph, dx.ADDR_GOAL_POSITION, 4)
        assert gr.addParam(1)
        assert gr.txRxPacket() == sdk.COMM_SUCCESS
        assert gr.getData(1, dx.ADDR_GOAL_POSITION, 4) == 1234
    finally:
        port.closePort()


def test_emulator_motor_honours_profile_velocity_and_torque(emu):
    emu.set_register(dx.ADDR_OPERATING_MODE, 1, 4)
    emu.set_register(dx.ADDR_PROFILE_VELOCITY, 4, 100)  # 22.9 rev/min = 1563 ticks/s
    emu.set_register(dx.ADDR_GOAL_POSITION, 4, 100_000)
    time.sleep(0.05)
    assert emu.present_ticks == 0 and not emu.register(dx.ADDR_MOVING, 1)  # torque off
    emu.set_register(dx.ADDR_TORQUE_ENABLE, 1, 1)
    t0, p0 = time.monotonic(), emu.present_ticks
    time.sleep(0.2)
    t1, p1 = time.monotonic(), emu.present_ticks
    assert (p1 - p0) / (t1 - t0) == pytest.approx(100 * 0.229 / 60 * 4096, rel=0.05)
    assert emu.register(dx.ADDR_MOVING, 1) == 1


# --- the tick formula ----------------------------------------------------------------------------


def test_ticks_formula_closed_form():
    cfg = config("/dev/null")
    assert cfg.ticks_of(0.001) == 4096 / (PITCH * 1e3) == 512  # 1 mm = 4096 / pitch_mm ticks
    assert cfg.ticks_of(0.05) == 25600
    assert cfg.l_of(512) == pytest.approx(0.001, abs=1e-15)
    for l_m in (0.0, 0.0123, 0.05, 0.18):
        assert abs(cfg.l_of(cfg.ticks_of(l_m)) - l_m) <= cfg.m_per_tick / 2
    rev = config("/dev/null", zero_ticks=100_000, direction=-1, zero_l_m=0.01)
    # l = zero_l + (ticks - zero_ticks) * pitch / ticks_per_rev * direction
    assert rev.l_of(100_000 - 512) == pytest.approx(0.011)
    assert rev.ticks_of(0.011) == 100_000 - 512
    assert cfg.profile_velocity == math.ceil(SPEED / PITCH * 60 / 0.229)  # 3276


# --- bring-up ------------------------------------------------------------------------------------


def test_connect_pings_checks_the_model_and_sets_position_mode(emu):
    emu.set_register(dx.ADDR_PROFILE_VELOCITY, 4, 0)
    with PlateServo(config(emu.path, model_number=1020)) as plate:
        assert plate.info.model_number == 1020 and plate.info.firmware == 52
        assert plate.info.l_m == 0.0
        assert emu.operating_mode == 4 and emu.torque_enabled
        assert emu.profile_velocity == plate.config.profile_velocity == 3276
    with pytest.raises(PlateServoError, match="model number 1020, expected 1060") as exc:
        PlateServo(config(emu.path, model_number=1060)).connect()
    assert "\n" not in str(exc.value)
    with pytest.raises(PlateServoError, match=r"ping: .*no status packet.*dead bus") as exc:
        PlateServo(config(emu.path, id=7, connect_timeout_s=0.3)).connect()
    assert "\n" not in str(exc.value) and exc.value.kind == "silent"
    with pytest.raises(PlateServoError, match=r"cannot open the port.*nothing there") as exc:
        PlateServo(config("/dev/does-not-exist", connect_timeout_s=0.3)).connect()
    assert "\n" not in str(exc.value) and exc.value.kind == "port"


def test_connect_waits_for_a_late_emulator_and_names_a_dead_bus(tmp_path):
    """A port that appears late, a servo that answers late: connect tries again; a bus that
    opens and never answers is named as such, within ``connect_timeout_s``."""
    link = tmp_path / "plate"
    with dx.DxlEmulator(dxl_id=1, velocity_limit=4000, speed_ticks_s=1e6) as e:
        timer = threading.Timer(0.6, lambda: os.symlink(e.path, link))  # late port
        timer.start()
        p = PlateServo(config(str(link), connect_timeout_s=3.0))
        t0 = time.monotonic()
        info = p.connect()
        timer.join()
        assert info.model_number == 1020 and p.connect_tries > 1
        assert 0.5 < time.monotonic() - t0 < 3.0
        p.close()
        e.set_no_answer(True)  # an emulator that answers late (a busy machine)
        threading.Timer(0.5, lambda: e.set_no_answer(False)).start()
        p = PlateServo(config(e.path, connect_timeout_s=3.0))
        assert p.connect().model_number == 1020 and p.connect_tries > 1
        p.close()
        e.set_no_answer(True)  # a dead bus: the port opens, nothing answers
        t0 = time.monotonic()
        with pytest.raises(PlateServoError, match="port opened but no servo answered"):
            PlateServo(config(e.path, connect_timeout_s=1.0)).connect()
        assert 1.0 <= time.monotonic() - t0 < 3.0


def test_connect_refuses_a_speed_above_the_velocity_limit(emu):
    emu.set_register(dx.ADDR_VELOCITY_LIMIT, 4, 210)  # XM430-W350 default, 48 rev/min
    with pytest.raises(PlateServoError, match=r"Profile Velocity 3276 .* Velocity Limit 210"):
        PlateServo(config(emu.path)).connect()


def test_connect_refuses_a_hardware_error(emu):
    emu.set_hardware_error(dx.HW_OVERHEATING)
    with pytest.raises(PlateServoError, match="hardware error overheating; reboot"):
        PlateServo(config(emu.path)).connect()


# --- commands ------------------------------------------------------------------------------------


def test_command_moves_the_servo_and_read_follows(plate, emu):
    goal = plate.config.ticks_of(0.05)
    elapsed, checks = drive(plate, 0.05, lambda c: abs(emu.present_ticks - goal) <= 1)
    assert elapsed is not None, f"servo at {emu.present_ticks}, goal {goal}"
    assert elapsed >= 0.05 / SPEED * 0.9  # never faster than the plate speed
    time.sleep(0.02)
    assert abs(plate.read() - 0.05) <= plate.config.m_per_tick  # within a tick
    assert emu.goal_ticks == goal
    assert all(c.ok for c in checks), [c.details for c in checks if not c.ok]


def test_range_clamp_is_reported_and_logged(plate, emu, caplog):
    caplog.set_level(logging.INFO, logger="comshift.flight.plate")
    cmd = plate.command(-0.01, now=time.monotonic() + 1.0)
    assert cmd.range_clamped and cmd.clamped and cmd.target_m == 0.0 and cmd.ok
    assert emu.goal_ticks == 0
    cmd = plate.command(0.5, now=time.monotonic() + 10.0)
    assert cmd.range_clamped and cmd.target_m == plate.config.l_max_m == cmd.sent_m
    assert emu.goal_ticks == plate.config.ticks_of(0.18)
    assert plate.counts["range_clamped"] == 2
    assert "clamped to 0.0000 m" in caplog.text and "clamped to 0.1800 m" in caplog.text
    cmd = plate.command(0.1, now=time.monotonic() + 20.0)
    assert not cmd.clamped


def test_rate_limit(emu):
    t = [100.0]
    plate = PlateServo(config(emu.path), clock=lambda: t[0])
    plate.connect()
    try:
        cmd = plate.command(0.05, now=100.01)  # 10 ms at 0.1 m/s: 1 mm
        assert cmd.rate_limited and cmd.sent_m == pytest.approx(0.001) and cmd.ticks == 512
        assert emu.goal_ticks == 512
        cmd = plate.command(0.05, now=100.02)
        assert cmd.sent_m == pytest.approx(0.002) and emu.goal_ticks == 1024
        cmd = plate.command(0.0, now=100.025)  # down again, 0.5 mm
        assert cmd.rate_limited and cmd.sent_m == pytest.approx(0.0015)
        cmd = plate.command(0.0025, now=101.0)  # within reach: not limited
        assert not cmd.rate_limited and cmd.sent_m == 0.0025
        assert plate.counts["rate_limited"] == 3
    finally:
        plate.close()


def test_stop_holds_until_resume(plate, emu):
    elapsed, _ = drive(plate, 0.05, lambda c: emu.present_ticks > 2000)
    assert elapsed is not None
    held = plate.stop()
    assert plate.held and abs(emu.goal_ticks - plate.config.ticks_of(held)) <= 1
    cmd = plate.command(0.1)
    assert cmd.held and not cmd.clamped
    assert abs(emu.goal_ticks - plate.config.ticks_of(held)) <= 1
    plate.resume()
    assert not plate.command(0.1).held


# --- faults --------------------------------------------------------------------------------------


def test_stall_detected_within_stall_time(plate, emu):
    emu.set_stall()
    elapsed, checks = drive(plate, 0.05, lambda c: PlateFault.STALL in c.faults)
    assert elapsed is not None, checks[-1]
    # STALL_TIME after the plate falls tolerance_m (10 ms at 0.1 m/s) behind, plus a cycle
    assert STALL_TIME <= elapsed <= STALL_TIME + 0.3
    assert "not following" in checks[-1].details[PlateFault.STALL]


def test_hardware_error_detected_at_the_next_check(plate, emu):
    assert plate.check().ok
    emu.set_hardware_error(dx.HW_OVERLOAD)
    c = plate.check()
    assert PlateFault.HARDWARE_ERROR in c.faults
    assert "0x20 (overload)" in c.details[PlateFault.HARDWARE_ERROR]
    assert not emu.torque_enabled  # the servo's Shutdown


@pytest.mark.parametrize(("fault", "text"), [("no_answer", "There is no status packet"),
                                              ("corrupt_crc", "Incorrect status packet")])
def test_comm_loss_detected_within_timeout(plate, emu, fault, text):
    t0 = time.monotonic()  # before the last valid status: the timeout counts from it
    assert plate.check().ok
    getattr(emu, f"set_{fault}")(True)
    while time.monotonic() - t0 < 2.0:
        c = plate.check()
        if c.faults:
            break
    elapsed = time.monotonic() - t0
    assert c.faults == {PlateFault.COMM_LOSS}
    assert TIMEOUT <= elapsed <= TIMEOUT + 0.25  # one SDK timeout is about 36 ms, plus load
    assert text in c.details[PlateFault.COMM_LOSS]
    assert plate.read() == c.l_m  # the last valid position meanwhile
    getattr(emu, f"set_{fault}")(False)
    assert plate.check().ok  # recovers at the first valid status


def test_out_of_range_detected(emu):
    cfg = config(emu.path, zero_ticks=10 * 512)  # the servo at tick 0 is l = -10 mm
    with PlateServo(cfg) as plate:
        c = plate.check()
        assert c.faults == {PlateFault.OUT_OF_RANGE}
        assert "-0.0100 m" in c.details[PlateFault.OUT_OF_RANGE]


# --- configuration -------------------------------------------------------------------------------


@pytest.mark.parametrize(("field", "value"), [
    ("port", ""), ("baud", 12345), ("id", 253), ("id", True), ("pitch_m_per_rev", 0.0),
    ("pitch_m_per_rev", math.nan), ("ticks_per_rev", 4096.0), ("zero_ticks", 1.5),
    ("direction", 0), ("l_max_m", -0.1), ("speed_m_s", 0.0), ("tolerance_m", 0.5),
    ("stall_time_s", 0.001), ("timeout_s", 0.0), ("operating_mode", 1),
    ("model_number", -1), ("torque_off_on_close", "yes"),
])
def test_config_errors_name_the_field(field, value):
    with pytest.raises(ComshiftInputError) as exc:
        config("/dev/ttyUSB0", **{field: value})
    msg = str(exc.value)
    assert msg.startswith(f"plate_servo.{field}:") and "\n" not in msg, msg


def test_config_mode_3_needs_the_range_in_one_turn_and_from_mapping():
    with pytest.raises(ComshiftInputError, match=r"^plate_servo.operating_mode: the range"):
        config("/dev/ttyUSB0", operating_mode=3)
    cfg = config("/dev/ttyUSB0", operating_mode=3, pitch_m_per_rev=0.2)  # 0.18 m < 1 rev
    assert cfg.ticks_of(0.18) == 3686
    with pytest.raises(ComshiftInputError, match=r"^flight.plate: unknown key 'pich'"):
        PlateServoConfig.from_mapping({"port": "/dev/x", "pich": 1}, where="flight.plate")
    with pytest.raises(ComshiftInputError, match=r"^flight.plate.speed_m_s: must be"):
        PlateServoConfig.from_mapping({"port": "/dev/x", "speed_m_s": -1}, where="flight.plate")
    assert PlateServoConfig.from_mapping({"port": "/dev/x"}).speed_m_s == 0.001


# --- shutdown ------------------------------------------------------------------------------------


def open_fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


def test_shutdown_leaves_no_thread_or_fd():
    threads, fds = set(threading.enumerate()), open_fds()
    emu = dx.DxlEmulator(velocity_limit=4000).start()
    plate = PlateServo(config(emu.path, torque_off_on_close=True))
    plate.connect()
    plate.command(0.01)
    plate.close()
    plate.close()  # twice is fine
    assert not emu.torque_enabled
    emu.stop()
    emu.stop()
    assert not emu.running
    assert set(threading.enumerate()) == threads
    assert open_fds() == fds
    c = plate.check()  # a closed node reports, never raises
    assert c.faults == {PlateFault.COMM_LOSS}
