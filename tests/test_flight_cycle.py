"""When the flight node cycles: on each odometry sample or on its clock, and the heartbeat's rate.

The node and the SITL vehicle in one process in lock step (simulated time): a link that can wait
for a sample steps the vehicle until one is there, as the DDS link's wait set blocks until one
arrives.
"""

from __future__ import annotations

import numpy as np

from comshift.flight.config import FlightConfig
from comshift.flight.node import Node
from comshift.flight.sitl import SitlVehicle, sitl_setup
from comshift.flight.supervisor import Supervisor, SupervisorConfig
from comshift.testing.local import LocalLink
from conftest import push_scenario


class WaitingLink(LocalLink):
    """A :class:`LocalLink` whose ``wait_odometry`` steps the vehicle until a sample waits."""

    vehicle: SitlVehicle

    def wait_odometry(self, timeout_s: float) -> bool:
        t_end = self.vehicle.t + timeout_s
        while self._inputs.odometry is None and self.vehicle.t < t_end - 1e-9:
            self.vehicle.step()
        return self._inputs.odometry is not None


def fly(cfg: FlightConfig, waiting: bool = True):
    scn = push_scenario(hold=2.0)
    link = WaitingLink() if waiting else LocalLink()
    setup = sitl_setup(scn)
    v = SitlVehicle(setup, cfg, link)
    link.vehicle = v

    def sleep(s: float) -> None:
        for _ in range(max(1, round(s / v.dt))):
            v.step()

    node = Node(scn, setup.controller_params, cfg, link, arm=True,
                supervisor=Supervisor(SupervisorConfig.from_mapping(cfg.supervisor)),
                clock=lambda: round(v.t * 1e9), sleep=sleep)
    return node.run(), link


def _cycle_event(res):
    return next(e for e in res.summary["events"] if e["cause"] == "cycle")


def test_odometry_at_the_control_rate_each_cycle_on_its_own_sample():
    res, _ = fly(FlightConfig(odometry_hz=250.0))
    assert res.summary["outcome"] == "complete", res.summary["reason"]
    assert res.summary["cycle"] == "odometry"
    assert "on each odometry sample (odometry at 250 Hz)" in _cycle_event(res)["message"]
    flown = res.log[res.log.supervisor_state > 0]
    stamps = flown.odometry_sample_us.to_numpy()
    assert (np.diff(stamps) > 0).all()  # every cycle on a sample of its own
    # and right after it: the sample's age when used is the vehicle's 5 ms mocap latency plus
    # at most one physics step (1 ms) of the lock step
    age = flown.odometry_age_ms.to_numpy()
    assert np.median(age) <= 6.0 + 1e-6 and age.max() <= 6.0 + 1e-6
    assert np.median(flown.period_us) == 4000.0


def test_odometry_slower_than_the_control_rate_cycles_on_the_clock_and_says_how_to_fix():
    res, _ = fly(FlightConfig(odometry_hz=100.0))
    assert res.summary["outcome"] == "complete", res.summary["reason"]
    assert res.summary["cycle"] == "clock"
    msg = _cycle_event(res)["message"]
    assert "odometry at 100 Hz" in msg and "rate_limit" in msg and "dds_topics.yaml" in msg
    flown = res.log[res.log.supervisor_state > 0]
    stamps = flown.odometry_sample_us.to_numpy()
    assert (np.diff(stamps) == 0).mean() > 0.5  # 2.5 cycles per sample: most reuse one


def test_a_link_that_cannot_wait_cycles_on_the_clock():
    res, _ = fly(FlightConfig(odometry_hz=250.0, cycle="odometry"), waiting=False)
    assert res.summary["cycle"] == "clock"


def test_heartbeat_at_its_rate_and_at_once_on_a_mode_change():
    res, link = fly(FlightConfig(odometry_hz=250.0, heartbeat_hz=20.0))
    assert res.summary["outcome"] == "complete", res.summary["reason"]
    engaged_s = (res.log.supervisor_state > 0).sum() / 250.0
    n = link.sent["heartbeat"]
    # 20 Hz while engaged (and while streaming before offboard), plus one per mode change
    assert 20.0 * engaged_s <= n <= 20.0 * (engaged_s + 2.0) + 4, (n, engaged_s)
