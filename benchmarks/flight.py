"""The flight node against the SITL vehicle over DDS: loop timing, latency and push force.

Usage (from the repository root, with the flight extra installed)::

    python benchmarks/flight.py [--minutes 5] [--odometry-hz 250] [--cycle auto]
                                [--load N] [--realtime-priority P] [--out FILE.json]

Starts ``comshift sitl`` and ``comshift fly --arm`` as two processes on a private DDS domain
(loopback interface), flying a push: approach, hand-over, then a push at dp = 0.6 m held for the
rest of ``--minutes``. ``--odometry-hz`` is the vehicle's odometry rate (the flight
configuration's ``odometry_hz``; 250 = the control rate, so the node cycles on each sample; 100 =
PX4's stock rate, the node on its clock), ``--load N`` keeps N busy processes beside both
(``tests/cpu_load.py``). Reports from the node's log: the control period (median, p99, p99
jitter), the compute time (the sample's arrival to the commands' write), the whole cycle's
work, deadline misses; from the vehicle: for each odometry sample the latency from its
publication to the first actuator command computed from it (its arrival at the vehicle's DDS
reader, and its publication by the node), and the steady push force
against ``comshift simulate`` of the same plan (MuJoCo).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from cpu_load import cpu_load


def plan(minutes: float) -> dict:
    """The flown plan: approach 4 s, hand-over 1 s, push at dp = 0.6 m for the rest."""
    hold = max(10.0, 60.0 * minutes - 5.0)
    return {"name": "flight_bench", "seed": 0, "wall": {"enabled": True, "x_m": 1.0},
            "initial": {"p_WB_m": [0.3, 0.0, 1.0]},
            "phases": [
                {"name": "approach", "duration_s": 4.0, "mode": "navigation", "dp_m": -0.1,
                 "position_m": [0.3, 0.0, 1.0], "ramp_s": 2.0},
                {"name": "handover", "duration_s": 1.0, "mode": "interaction"},
                {"name": "push", "duration_s": hold, "mode": "interaction", "dp_m": 0.6,
                 "ramp_s": 1.5}]}


def main() -> None:
    """Fly, measure, print and store."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--keep", type=Path, help="keep the runs' folders here")
    ap.add_argument("--odometry-hz", type=float, default=250.0)
    ap.add_argument("--cycle", choices=("auto", "odometry", "clock"), default="auto")
    ap.add_argument("--load", type=int, default=0, help="busy processes beside the flight")
    ap.add_argument("--realtime-priority", type=int, default=0,
                    help="the flight configuration's realtime_priority (SCHED_FIFO; root)")
    args = ap.parse_args()
    env = {**os.environ, "ROS_DOMAIN_ID": str(100 + os.getpid() % 100)}
    with tempfile.TemporaryDirectory() as tmp:
        d = args.keep or Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        scn = plan(args.minutes)
        (d / "plan.yaml").write_text(yaml.safe_dump(scn))
        (d / "flight.yaml").write_text(yaml.safe_dump({
            "wait_for_vehicle_s": 30.0, "odometry_hz": args.odometry_hz, "cycle": args.cycle,
            "realtime_priority": args.realtime_priority}))
        duration = sum(p["duration_s"] for p in scn["phases"]) + 20.0
        with cpu_load(args.load):
            sitl = subprocess.Popen([sys.executable, "-m", "comshift", "sitl",
                                     str(d / "plan.yaml"), "--config", str(d / "flight.yaml"),
                                     "--duration", str(duration), "--out", str(d / "sitl")],
                                    env=env, stderr=subprocess.PIPE, text=True)
            for line in sitl.stderr:  # its kernels loaded (or compiled): start the node
                sys.stderr.write(line)
                if "start `comshift fly` now" in line:
                    break
            else:
                raise SystemExit(f"flight.py: comshift sitl ended (exit {sitl.wait()}) "
                                 "before it was ready")
            threading.Thread(target=lambda: sys.stderr.writelines(sitl.stderr),
                             daemon=True).start()
            subprocess.run([sys.executable, "-m", "comshift", "fly", str(d / "plan.yaml"),
                            "--arm", "--config", str(d / "flight.yaml"), "--quiet", "--out",
                            str(d / "fly")], env=env, check=False)
            sitl.wait()
        log = pd.read_parquet(d / "fly" / "log.parquet")
        summary = json.loads((d / "fly" / "summary.json").read_text())
        truth = pd.read_parquet(d / "sitl" / "truth.parquet")
        latency = json.loads((d / "sitl" / "latency.json").read_text())
        sim = subprocess.run([sys.executable, "-m", "comshift", "simulate", str(d / "plan.yaml"),
                              "--quiet", "--out", str(d / "sim")], env=env, check=True)
        del sim
        sim_sum = json.loads((d / "sim" / "summary.json").read_text())
    engaged = log[log.supervisor_state > 0]
    period = engaged.period_us.to_numpy()[1:]
    flown = truth[truth.node_flies > 0]  # while the node flew the vehicle (interaction)
    f_fly = flown[flown.t_s > flown.t_s.max() - 0.5 * (60 * args.minutes - 5)].f_n_N
    f_sim = next(p for p in sim_sum["phases"] if p["name"] == "push")["f_contact_mean_N"]
    out = {
        "minutes": args.minutes, "odometry_hz": args.odometry_hz, "load": args.load,
        "realtime_priority": args.realtime_priority,
        "cycle": summary.get("cycle"), "loadavg_1min_after": os.getloadavg()[0],
        "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True, cwd=Path(__file__).parent).stdout.strip(),
        "outcome": summary["outcome"], "cycles": len(engaged),
        "events": [(round(e["t_s"], 2), e["cause"]) for e in summary["events"]],
        "period_us": {"median": float(np.median(period)),
                      "p99": float(np.percentile(period, 99))},
        "period_jitter_p99_us": float(np.percentile(np.abs(period - 4000.0), 99)),
        "compute_us": {"median": float(engaged.compute_us.median()),
                       "p99": float(engaged.compute_us.quantile(0.99)),
                       "max": float(engaged.compute_us.max())},
        "cycle_us": {"median": float(engaged.cycle_us.median()),
                     "p99": float(engaged.cycle_us.quantile(0.99)),
                     "max": float(engaged.cycle_us.max())},
        "deadline_misses": int(engaged.deadline_missed.sum()),
        "odometry_age_ms": {"median": float(engaged.odometry_age_ms.median()),
                            "p99": float(engaged.odometry_age_ms.quantile(0.99))},
        **latency,
        "push_force_N": {"flown": float(f_fly.mean()), "simulated": float(f_sim),
                         "relative_difference": float(f_fly.mean() / f_sim - 1.0)},
    }
    print(json.dumps(out, indent=2))
    if args.out:
        args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
