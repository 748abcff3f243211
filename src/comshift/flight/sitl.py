"""The software-in-the-loop vehicle (``comshift sitl``): PX4's part, played against the flight node.

A :class:`SitlVehicle` steps the MuJoCo plant of a scenario in real time (1 kHz) and answers as
PX4 would on the same topics (:mod:`comshift.flight.link`):

* **out**: ``VehicleOdometry`` in NED/FRD at 100 Hz with the motion-capture model's noise and
  latency (the sensor model of ``simulate``), ``VehicleStatus`` (armed, navigation state) at
  5 Hz, ``VehicleCommandAck`` for every command, ``EscStatus`` (rotor speeds) at 100 Hz: the
  rates of PX4's ``dds_topics.yaml`` (release 1.17; ``esc_status`` is comshift's addition);
  stamped as PX4 stamps them with time sync on: ``timestamp`` the publication time and
  ``timestamp_sample`` the measurement time, both on the companion's epoch clock;
* **in**: ``OffboardControlMode`` (the heartbeat), ``ActuatorMotors`` and ``ActuatorServos``
  (direct actuator control), ``TrajectorySetpoint`` (PX4's position control flies it: a stand-in,
  comshift's navigation law on the plant's own parameter copy), ``VehicleCommand`` (arm, disarm,
  offboard, hold, land, kill);
* **PX4's semantics**: offboard is accepted only while the heartbeat streams, and arming in
  offboard only while it still streams (else the command is temporarily rejected, as PX4's
  commander answers); when the heartbeat stops for :data:`OFFBOARD_LOSS_S` the vehicle holds
  its position (PX4's offboard-loss failsafe); land descends at :data:`LAND_SPEED_M_S` and
  disarms on the ground; kill stops the rotors.

The vehicle starts armed-ready, hovering at the scenario's initial state (as if PX4 had taken
off and held), disarmed from the node's point of view until it arms.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from comshift.control import Controller, Mode
from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE
from comshift.flight import realtime as rt
from comshift.flight.config import FlightConfig, rotor_speeds, tilt_of_servo
from comshift.model.wrench import thrust_coefficients
from comshift.sim import sensors as sn
from comshift.sim.phases import wall_of
from comshift.sim.setup import RunSetup, initial_state, resolve

#: Time without a heartbeat after which an offboard vehicle holds [s] (PX4's COM_OF_LOSS_T).
OFFBOARD_LOSS_S = 0.5
#: Descent speed of PX4's land mode [m/s].
LAND_SPEED_M_S = 0.5
#: Navigation states reported (PX4's VehicleStatus.NAVIGATION_STATE_*).
NAV_POSCTL, NAV_AUTO_LOITER, NAV_AUTO_LAND, NAV_OFFBOARD = 2, 4, 18, 14
#: Publication rates [Hz] of PX4's ``dds_topics.yaml`` (release 1.17): vehicle_status; esc_status
#: is not in PX4's file (comshift's addition, at the ESC rate). vehicle_odometry's is the flight
#: configuration's ``odometry_hz`` (PX4's 100 Hz by default).
STATUS_HZ, ESC_HZ = 5.0, 100.0
#: PX4's ``VEHICLE_CMD_RESULT_*``: accepted, temporarily rejected.
ACCEPTED, TEMPORARILY_REJECTED = 0, 1

E, RF, O = ESTIMATE.ix, REFERENCE.ix, OUTPUT.ix


@dataclass
class Commands:
    """What the node sent since the last poll (None where nothing came)."""

    heartbeat: tuple[bool, bool] | None = None  # (direct_actuator, position)
    motors: np.ndarray | None = None  # (12,) normalised
    servos: np.ndarray | None = None  # (8,) normalised
    setpoint: tuple[np.ndarray, float] | None = None  # (p_WD (3,) in W [m], yaw [rad])
    commands: list[str] = field(default_factory=list)


class VehicleBus(Protocol):
    """The SITL vehicle's side of the link (DDS, or an in-process double)."""

    def poll_commands(self) -> Commands:
        """Everything the node sent since the last call (non-blocking)."""

    def odometry(self, t_s: float, p_WB: np.ndarray, v_WB_W: np.ndarray, R_WB: np.ndarray,
                 w_WB_B: np.ndarray, age_s: float = 0.0) -> None:
        """Publish one odometry sample measured ``age_s`` before now (comshift's frames)."""

    def status(self, armed: bool, nav_state: int, failsafe: bool = False) -> None:
        """Publish ``VehicleStatus`` (``failsafe``: PX4's own failsafe is active)."""

    def ack(self, name: str, result: int) -> None:
        """Publish the ``VehicleCommandAck`` of command ``name``."""

    def esc(self, omega_rad_s: np.ndarray) -> None:
        """Publish the rotor speeds (``EscStatus``)."""


class SitlVehicle:
    """The simulated vehicle (see the module docstring).

    Args:
        setup: the scenario's setup (engine MuJoCo; its plant parameter copy is the vehicle).
        cfg: the flight configuration (the actuator maps must match the node's).
        bus: the link to the node.
        plate: ``(emulator, servo config)``: a Dynamixel emulator whose present position,
            through the servo configuration's lead screw, drives the plate; or None (the plate
            then stays where it starts).
    """

    def __init__(self, setup: RunSetup, cfg: FlightConfig, bus: VehicleBus,
                 plate: Any = None) -> None:
        from comshift.sim.mujoco_plant import MujocoPlant

        self.setup, self.cfg, self.bus, self.plate = setup, cfg, bus, plate
        scn = setup.scenario
        self.dt = 1.0 / scn.physics_rate_hz
        pp = setup.plant_params
        wall = wall_of(scn) if scn.wall.enabled else None
        from comshift.sim.setup import contact_params

        self.plant = MujocoPlant(contact_params(setup), self.dt, initial_state(setup), wall)
        self.sensors = sn.SensorSuite(pp, setup.seed, ideal=scn.sensors == "ideal")
        self.k_t = thrust_coefficients(pp)
        self.thrust_max = self.k_t * pp.rotor.omega_max_rad_s ** 2
        # PX4's position control (a stand-in): the navigation law on the plant's own copy
        self.position_control = Controller(pp)
        self.position_control.reset(None, Mode.NAVIGATION)
        self._est, self._ref, self._out = ESTIMATE.zeros(), REFERENCE.zeros(), OUTPUT.zeros()
        self.armed = False
        self.nav_state = NAV_POSCTL
        self.hold_point = self.plant.state.p_WB.copy()
        self.hold_yaw = 0.0
        self.setpoint: tuple[np.ndarray, float] | None = None
        self.direct = False
        self.last_heartbeat = -math.inf
        self.omega_cmd = self.plant.state.omega.copy()
        self.tilt_cmd = 0.0
        self.plate_cmd = self.plant.state.plate_l_m
        self.t = 0.0
        self._next_odom = 0.0
        self._next_status = 0.0
        self._next_esc = 0.0
        self.killed = False
        #: PX4's own failsafe flag (``VehicleStatus.failsafe``; a test raises it)
        self.failsafe = False
        #: Rotors (0-based) that have failed: they spin down whatever they are commanded, and
        #: the ESC report says so (a test or a fault injection fills it)
        self.rotors_lost: list[int] = []
        #: The truth of every physics step that ends a control period: t, p_WB (3), f_n, plate_l,
        #: whether the node flew the vehicle (offboard, direct actuators, heartbeat fresh), and
        #: the epoch time [us] its messages are stamped with (the node log's ``time_us``).
        self.record: list[tuple[float, ...]] = []

    # ---------------------------------------------------------------- PX4's part
    def _handle(self, c: Commands) -> None:
        if c.heartbeat is not None:
            self.last_heartbeat = self.t
            self.direct = c.heartbeat[0]
        if c.motors is not None:
            self.omega_cmd = rotor_speeds(c.motors, self.k_t, self.thrust_max, self.cfg.motors)
        if c.servos is not None:
            u = float(np.nan_to_num(c.servos[self.cfg.servo.index], nan=0.0))
            self.tilt_cmd = tilt_of_servo(u, self.cfg.servo)
        if c.setpoint is not None:
            self.setpoint = c.setpoint
        for name in c.commands:
            self.bus.ack(name, self._command(name))

    def _command(self, name: str) -> int:
        """Carry out a command as PX4 would; PX4's result code."""
        s = self.plant.state
        streaming = self.t - self.last_heartbeat <= OFFBOARD_LOSS_S
        if name == "arm":
            if self.killed or (self.nav_state == NAV_OFFBOARD and not streaming):
                return TEMPORARILY_REJECTED  # PX4: arming denied, no offboard signal
            self.armed = True
        elif name == "disarm":
            self.armed = False
        elif name == "offboard":
            if not streaming:
                return TEMPORARILY_REJECTED  # PX4: mode switch rejected, no offboard signal
            self.nav_state = NAV_OFFBOARD
        elif name == "hold":
            self.nav_state = NAV_AUTO_LOITER
            self.hold_point = s.p_WB.copy()
        elif name == "land":
            self.nav_state = NAV_AUTO_LAND
            self.hold_point = s.p_WB.copy()
        elif name == "kill":
            self.killed = True
            self.armed = False
        return ACCEPTED

    def _px4_control(self) -> None:
        """PX4's failsafes and position control: the rotor and tilt commands of this step."""
        s = self.plant.state
        if self.nav_state == NAV_OFFBOARD and self.t - self.last_heartbeat > OFFBOARD_LOSS_S:
            self.nav_state = NAV_AUTO_LOITER  # PX4's offboard-loss failsafe: hold position
            self.hold_point = s.p_WB.copy()
        if self.killed or (not self.armed and self.nav_state != NAV_POSCTL):
            self.omega_cmd = np.zeros(8)
            return
        if self.nav_state == NAV_OFFBOARD and self.direct:
            return  # the node's actuator commands stand
        if self.nav_state == NAV_OFFBOARD and self.setpoint is not None:
            p, yaw = self.setpoint
        else:
            if self.nav_state == NAV_AUTO_LAND:
                self.hold_point[2] = max(self.hold_point[2] - LAND_SPEED_M_S * self.dt, 0.0)
            p, yaw = self.hold_point, self.hold_yaw
        self._position_control(p, yaw)

    def _position_control(self, p_WD: np.ndarray, yaw: float) -> None:
        est = self.sensors.estimate(self.plant.state)
        from comshift.control.types import Reference

        cmd, _ = self.position_control.step(self.t, est, Reference(
            mode=Mode.NAVIGATION, p_WD=np.asarray(p_WD, float), yaw_rad=yaw,
            plate_goal_m=self.plate_cmd))
        self.omega_cmd = cmd.omega_rad_s
        self.tilt_cmd = 0.0

    # ---------------------------------------------------------------- stepping
    def step(self) -> None:
        """One physics step: commands in, PX4's part, MuJoCo, sensors, messages out."""
        self._handle(self.bus.poll_commands())
        if self.plate is not None:
            emulator, servo = self.plate
            self.plate_cmd = float(servo.l_of(emulator.present_ticks))
        n_ctrl = max(1, round(1.0 / (self.setup.controller_params.control.rate_hz * self.dt)))
        if round(self.t / self.dt) % n_ctrl == 0:
            self._px4_control()
        # with a servo emulator the servo sets the plate's pace; the screw follows it at once
        omega = self.omega_cmd
        if self.rotors_lost:
            omega = omega.copy()
            omega[self.rotors_lost] = 0.0
        s = self.plant.step(omega, self.tilt_cmd, self.plate_cmd,
                            1.0 if self.plate is not None else None)
        self.t = s.t
        if round(self.t / self.dt) % n_ctrl == 0:
            node_flies = (self.nav_state == NAV_OFFBOARD and self.direct
                          and self.t - self.last_heartbeat <= OFFBOARD_LOSS_S)
            self.record.append((s.t, *s.p_WB.tolist(), s.f_n_N, s.plate_l_m, float(node_flies),
                                time.time_ns() // 1000))
        self.sensors.sample(s)
        if self.t + 1e-12 >= self._next_odom:
            est = self.sensors.estimate(s)
            self.bus.odometry(self.t, est.p_WB, est.v_WB_W, est.R_WB, est.w_WB_B,
                              age_s=self.setup.plant_params.sensors.mocap.latency_s)
            self._next_odom += 1.0 / self.cfg.odometry_hz
        if self.t + 1e-12 >= self._next_status:
            self.bus.status(self.armed and not self.killed, self.nav_state, self.failsafe)
            self._next_status += 1.0 / STATUS_HZ
        if self.t + 1e-12 >= self._next_esc:
            self.bus.esc(s.omega)
            self._next_esc += 1.0 / ESC_HZ

    def run(self, duration_s: float, *, realtime: bool = True, wait_for_node_s: float = 0.0,
            on_wait: Any = None, on_node: Any = None, on_ready: Any = None) -> bool:
        """Step for ``duration_s`` of simulated time, in real time unless ``realtime=False``.

        With ``wait_for_node_s`` > 0 the vehicle first steps (PX4 holding it, its topics
        published) until the node's first heartbeat (``OffboardControlMode``), at most that
        long in real time, and ``duration_s`` counts from the heartbeat: a node started late
        still finds its whole plan ahead. ``on_wait(seconds_waited)`` is called about every
        5 s of waiting (the CLI says it is waiting), ``on_node(seconds_waited)`` once the
        heartbeat came; ``on_ready()`` once the first step is done (its kernels compiled or
        loaded, its first messages out: the moment to start the node).

        Returns:
            False when the wait ended without a heartbeat (then nothing more is stepped).
        """
        gc_was = gc.isenabled()
        gc.disable()  # no collector pauses while the vehicle runs in real time
        try:
            self.step()  # the first step compiles (or loads) the plant's kernels
            if on_ready is not None:
                on_ready()
            with rt.hold(self.cfg.realtime_priority if realtime else 0):
                if wait_for_node_s > 0:
                    t0, k, told = time.monotonic(), 0, 0.0
                    while self.last_heartbeat == -math.inf:
                        waited = time.monotonic() - t0
                        if waited >= wait_for_node_s:
                            return False
                        if on_wait is not None and waited - told >= 5.0:
                            told = waited
                            on_wait(waited)
                        self._pace(realtime, t0, k)
                        self.step()
                        k += 1
                    if on_node is not None:
                        on_node(time.monotonic() - t0)
                n = round(duration_s / self.dt)
                t0 = time.monotonic()
                for k in range(n):
                    self._pace(realtime, t0, k)
                    self.step()
        finally:
            if gc_was:
                gc.enable()
        return True

    def _pace(self, realtime: bool, t0: float, k: int) -> None:
        """Wait for step ``k``'s real time; behind it, yield now and then (not to starve)."""
        if realtime:
            lag = t0 + k * self.dt - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            elif k % 50 == 0:
                time.sleep(1e-4)

    def write_truth(self, out_dir: Any) -> None:
        """Write the recorded truth (t, p_WB, f_n, plate) to ``out_dir/truth.parquet``.

        And ``latency.json`` (odometry-to-command latency) beside it: both as one (a full disk
        replaces neither); without latency samples, a stale ``latency.json`` is removed.
        """
        import json
        from pathlib import Path

        import pandas as pd

        from comshift.sim.summary import atomic_write_all

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        df = pd.DataFrame(self.record, columns=["t_s", "p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m",
                                                "f_n_N", "plate_l_m", "node_flies",
                                                "timestamp_us"])
        lat = np.array(getattr(self.bus, "latency_us", []), dtype=float)
        sent = np.array(getattr(self.bus, "latency_sent_us", []), dtype=float)

        def stats(x: np.ndarray) -> dict[str, Any]:
            return {"samples": int(x.size), "median": float(np.median(x)),
                    "p99": float(np.percentile(x, 99)), "max": float(x.max())}

        text = json.dumps({
            "odometry_to_command_latency_us": stats(lat),
            **({"odometry_to_command_sent_us": stats(sent)} if sent.size else {}),
            "definition": "from an odometry sample's publication by the vehicle to the "
            "arrival of the first actuator command computed from it at the vehicle's DDS "
            "reader, and to that command's publication by the node (DDS source time "
            "stamp); one clock"}, indent=2) if lat.size else None
        atomic_write_all([(out / "truth.parquet", lambda p: df.to_parquet(p, index=False)),
                          *([(out / "latency.json", lambda p: Path(p).write_text(text + "\n"))]
                            if text is not None else [])])
        if text is None:
            (out / "latency.json").unlink(missing_ok=True)


def sitl_setup(scenario: Any, params_file: str | None = None, seed: int | None = None,
               sets: dict[str, Any] | None = None) -> RunSetup:
    """The MuJoCo setup the SITL vehicle simulates (the plant's copy of the parameters)."""
    return resolve(scenario, params_file=params_file, sets=sets, engine="mujoco", seed=seed)
