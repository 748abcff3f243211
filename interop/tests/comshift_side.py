"""comshift's end of a ROS 2 case, in a process of its own (one Cyclone DDS participant, fresh).

Run with comshift's Python: ``python comshift_side.py MODE --domain D --ns NS --duration S``.

- ``fly``: :class:`comshift.flight.link.DdsLink` writes every ``fmu/in`` topic at 20 Hz
  (heartbeat, motors, servos, set point, an arm command);
- ``sitl``: :class:`comshift.flight.link.DdsBus` writes every ``fmu/out`` topic at 20 Hz;
- ``link``: ``DdsLink.poll()`` at 100 Hz, printing what arrives (odometry, armed/offboard).

comshift's own Cyclone DDS configuration (:func:`comshift.flight.link.dds_config`, loopback);
a user's settings come, as for ``comshift fly``, from ``$CYCLONEDDS_URI``. Prints one JSON object
per line: ``ready`` once the participant exists, then ``rx`` (``link``), ``done``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from comshift.flight import link as link_module
from comshift.flight.config import FlightConfig

MOTORS = [0.0625 * i for i in range(8)] + [math.nan] * 4
SERVOS = [-0.5] + [math.nan] * 7
SITL_SAMPLE_AGE_S = 0.0125  # the SITL's odometry: timestamp - timestamp_sample [s]


def main(argv: list[str]) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("fly", "sitl", "link"))
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--ns", default="")
    ap.add_argument("--duration", type=float, default=30.0)
    args = ap.parse_args(argv)
    cfg = FlightConfig(domain_id=args.domain, namespace=args.ns, interfaces="loopback")
    end = (link_module.DdsBus if args.mode == "sitl" else link_module.DdsLink)(cfg)
    print(json.dumps({"ev": "ready", "mode": args.mode}), flush=True)
    t_end = time.monotonic() + args.duration
    n = 0
    while time.monotonic() < t_end:
        if args.mode == "fly":
            end.heartbeat(direct_actuator=True, position=False)
            end.actuators(np.array(MOTORS), np.array(SERVOS), sample_us=777)
            end.setpoint(np.array([0.5, -1.0, 2.0]), -0.75)
            end.command("arm")
            time.sleep(0.05)
        elif args.mode == "sitl":
            end.odometry(0.0, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.eye(3),
                         np.array([0.01, 0.02, 0.03]), age_s=SITL_SAMPLE_AGE_S)
            end.status(True, 14)
            end.esc(np.full(8, 100.0))
            time.sleep(0.05)
        else:
            inp = end.poll()
            if inp.odometry is not None:
                o = inp.odometry
                print(json.dumps({"ev": "rx", "what": "odometry", "t_us": time.time_ns() // 1000,
                                  "p_WB": o.p_WB.tolist(), "v_WB_W": o.v_WB_W.tolist(),
                                  "w_WB_B": o.w_WB_B.tolist(), "R_WB": o.R_WB.tolist(),
                                  "stamp_us": o.stamp_us, "sample_us": o.sample_us}),
                      flush=True)
            if inp.armed is not None:
                print(json.dumps({"ev": "rx", "what": "status", "armed": inp.armed,
                                  "offboard": inp.offboard}), flush=True)
            time.sleep(0.01)
        n += 1
    print(json.dumps({"ev": "done", "cycles": n}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
