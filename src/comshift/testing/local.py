"""An in-process link between the flight node and the SITL vehicle (no DDS), for tests.

:class:`LocalLink` is both ends at once: the node's :class:`~comshift.flight.node.Link` and the
vehicle's :class:`~comshift.flight.sitl.VehicleBus`, passing the same values the DDS link
carries (latest sample wins, as with a depth-1 reader). The DDS link (:mod:`comshift.flight.link`)
is what flies; this one lets a test run the node and the vehicle in one process, step by step.
"""

from __future__ import annotations

import threading

import numpy as np

from comshift.flight.engage import COMMAND_IDS, Ack
from comshift.flight.node import Inputs
from comshift.flight.odometry import Odometry
from comshift.flight.sitl import NAV_OFFBOARD, Commands


class LocalLink:
    """Both ends of a link in one process (thread-safe).

    Args:
        odometry_delay_s: extra age added to each odometry sample's stamp [s] (fault tests).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inputs = Inputs()
        self._commands = Commands()
        self.sent: dict[str, int] = {}
        self.odometry_stopped = False
        self.odometry_nan = False
        self.odometry_over: dict = {}

    # ---------------------------------------------------------------- node side
    def poll(self) -> Inputs:
        """Everything the vehicle sent since the last call."""
        with self._lock:
            out, self._inputs = self._inputs, Inputs()
        return out

    def heartbeat(self, *, direct_actuator: bool, position: bool) -> None:
        """The offboard heartbeat."""
        with self._lock:
            self._commands.heartbeat = (direct_actuator, position)
            self._count("heartbeat")

    def actuators(self, motors: np.ndarray, servos: np.ndarray, sample_us: int = 0) -> None:
        """Direct actuator commands (PX4's normalised units)."""
        with self._lock:
            self._commands.motors = np.array(motors, dtype=float)
            self._commands.servos = np.array(servos, dtype=float)
            self._count("actuators")

    def setpoint(self, p_WD: np.ndarray, yaw_rad: float) -> None:
        """A position set point for PX4."""
        with self._lock:
            self._commands.setpoint = (np.array(p_WD, dtype=float), float(yaw_rad))
            self._count("setpoint")

    def command(self, name: str) -> None:
        """A vehicle command."""
        with self._lock:
            self._commands.commands.append(name)
            self._count(name)

    def _count(self, key: str) -> None:
        self.sent[key] = self.sent.get(key, 0) + 1

    # ---------------------------------------------------------------- vehicle side
    def poll_commands(self) -> Commands:
        """Everything the node sent since the last call."""
        with self._lock:
            out, self._commands = self._commands, Commands()
        return out

    def odometry(self, t_s: float, p_WB: np.ndarray, v_WB_W: np.ndarray, R_WB: np.ndarray,
                 w_WB_B: np.ndarray, age_s: float = 0.0) -> None:
        """One odometry sample measured ``age_s`` before ``t_s`` (stamped in simulated time).

        Dropped while ``odometry_stopped``; NaN while ``odometry_nan``; ``odometry_over`` (a
        mapping of :class:`~comshift.flight.odometry.Odometry` fields) overrides fields.
        """
        if self.odometry_stopped:
            return
        p = np.full(3, np.nan) if self.odometry_nan else np.array(p_WB, dtype=float)
        o = Odometry(float(t_s), p, np.array(v_WB_W, dtype=float), np.array(R_WB, dtype=float),
                     np.array(w_WB_B, dtype=float), stamp_us=round(t_s * 1e6),
                     sample_us=round((t_s - age_s) * 1e6))
        for key, value in self.odometry_over.items():
            setattr(o, key, value(o) if callable(value) else value)
        with self._lock:
            self._inputs.odometry = o

    def status(self, armed: bool, nav_state: int, failsafe: bool = False) -> None:
        """Armed and offboard flags, PX4's failsafe flag."""
        with self._lock:
            self._inputs.armed = bool(armed)
            self._inputs.offboard = nav_state == NAV_OFFBOARD
            self._inputs.px4_failsafe = bool(failsafe)

    def ack(self, name: str, result: int) -> None:
        """PX4's ``VehicleCommandAck`` of the command ``name``."""
        with self._lock:
            self._inputs.acks.append(Ack(COMMAND_IDS[name], int(result)))

    def esc(self, omega_rad_s: np.ndarray) -> None:
        """Rotor speeds."""
        with self._lock:
            self._inputs.rotor_speeds_rad_s = np.array(omega_rad_s, dtype=float)
