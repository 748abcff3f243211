"""The plate servo beside the control loop: a thread that commands and reads it at 20 Hz.

A Dynamixel bus at the factory 57600 bit/s needs about 10 ms for a write and a read, more than a
250 Hz control period, so the plate runs beside the loop (as the paper's second node did): the loop
hands its latest plate command over and takes the latest measured position and faults back,
without waiting on the bus.
"""

from __future__ import annotations

import math
import threading
import time

from comshift.flight.plate import PlateServo, PlateServoConfig

#: Bus cycles per second.
RATE_HZ = 20.0


class PlateThread:
    """Runs a :class:`~comshift.flight.plate.PlateServo` in a daemon thread.

    Args:
        config: the servo's configuration (``plate:`` of the flight configuration).
    """

    def __init__(self, config: PlateServoConfig) -> None:
        self.servo = PlateServo(config)
        self.info = self.servo.connect()
        self._lock = threading.Lock()
        self._cmd = self.info.l_m
        self._hold = False
        self.l_m = self.info.l_m
        self.fault: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="comshift-plate", daemon=True)
        self._thread.start()

    def command(self, l_m: float, hold: bool) -> None:
        """The loop's latest plate command [m]; ``hold`` stops the plate where it is."""
        with self._lock:
            if math.isfinite(l_m):
                self._cmd = l_m
            self._hold = hold

    def _run(self) -> None:
        period = 1.0 / RATE_HZ
        held = False
        while not self._stop.is_set():
            t0 = time.monotonic()
            with self._lock:
                cmd, hold = self._cmd, self._hold
            if hold and not held:
                self.servo.stop()
            elif not hold and held:
                self.servo.resume()
            held = hold
            if not hold:
                self.servo.command(cmd)
            check = self.servo.check()
            with self._lock:
                self.l_m = check.l_m if math.isfinite(check.l_m) else self.l_m
                self.fault = next((f.value for f in check.faults), None)
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def close(self) -> None:
        """Stop the thread and close the port."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.servo.close()
