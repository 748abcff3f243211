"""Rehearse a plan N times in a row: ``comshift sitl`` with the emulated plate + ``fly --arm``.

Usage (from the repository root, with the flight extra installed)::

    python benchmarks/rehearsal.py [--plan scenario1-fast-v1] [--runs 10] [--load 2]
                                   [--realtime-priority 20] [--odometry-hz 250] [--out FILE.json]

Each run: the SITL vehicle with its emulated plate servo on a pseudo-terminal (``--plate-link``),
the node armed with the example flight configuration (``examples/flight-sitl.yaml``, its plate
port set to the run's link), both on a private DDS domain (loopback), ``--load N`` busy
processes beside them (``tests/cpu_load.py``). Judged from ``fly``'s own ``summary.json``: the
outcome, each plate goal (within the supervisor's plate tolerance, 5 mm by default), and each
pushing phase's force (the node's online wrench observer) against ``comshift simulate`` of the
same plan. Prints one line per run and a verdict; ``--out`` keeps the figures as JSON.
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

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from cpu_load import cpu_load  # noqa: E402

#: A pushing phase: its simulated mean force is above this [N].
PUSHING_N = 1.0


def comshift(*args: str, env: dict, **kw) -> subprocess.Popen:
    """``python -m comshift ARGS`` in the background."""
    return subprocess.Popen([sys.executable, "-m", "comshift", *args], env=env, **kw)


def one_run(plan: str, cfg: dict, d: Path, env: dict) -> dict:
    """Fly once; returns fly's summary (or why there is none)."""
    d.mkdir(parents=True, exist_ok=True)
    link = Path(tempfile.gettempdir()) / f"comshift-rehearsal-{os.getpid()}-{d.name}"
    run_cfg = {**cfg, "plate": {**cfg.get("plate", {}), "port": str(link)}}
    (d / "flight.yaml").write_text(yaml.safe_dump(run_cfg))
    sitl = comshift("sitl", plan, "--plate-link", str(link), "--config", str(d / "flight.yaml"),
                    "--out", str(d / "sitl"), env=env, stderr=subprocess.PIPE, text=True)
    log = []
    for line in sitl.stderr:
        log.append(line)
        if "start `comshift fly` now" in line:
            break
    else:
        return {"outcome": "sitl_failed", "reason": "".join(log[-3:]).strip()}
    threading.Thread(target=lambda: log.extend(sitl.stderr), daemon=True).start()
    fly = comshift("fly", plan, "--arm", "--config", str(d / "flight.yaml"), "--quiet", "--out",
                   str(d / "fly"), env=env, stderr=subprocess.PIPE, text=True)
    _, err = fly.communicate()
    sitl.wait()
    path = d / "fly" / "summary.json"
    if not path.exists():
        return {"outcome": "no_summary", "reason": err.strip().splitlines()[-1:] or ""}
    return json.loads(path.read_text())


def judge(fly: dict, sim: dict) -> dict:
    """Outcome, plate goals and per-phase force differences of one run."""
    sim_f = {p["name"]: p["f_contact_mean_N"] for p in sim["phases"]}
    forces = []
    for p in fly.get("phases", []):
        f_sim = sim_f.get(p["name"])
        if f_sim is not None and f_sim > PUSHING_N and p.get("f_contact_mean_N") is not None:
            forces.append((p["name"], p["f_contact_mean_N"], f_sim,
                           p["f_contact_mean_N"] / f_sim - 1.0))
    goals = fly.get("plate_goals", [])
    return {"outcome": fly.get("outcome"), "reason": fly.get("reason"),
            "plate_goals": [(g["phase"], g["goal_m"], g["measured_m"], g["reached"])
                            for g in goals],
            "plate_ok": bool(goals) and all(g["reached"] for g in goals),
            "forces": forces,
            "worst_force": max((abs(x[3]) for x in forces), default=None),
            "deadline_misses": fly.get("deadline_misses"),
            "compute_us": fly.get("compute_us"), "cycle": fly.get("cycle")}


def main() -> int:
    """Rehearse, judge, print and store; exit 0 when every run passed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", default="scenario1-fast-v1")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--load", type=int, default=2)
    ap.add_argument("--realtime-priority", type=int, default=0)
    ap.add_argument("--odometry-hz", type=float, default=250.0)
    ap.add_argument("--tolerance", type=float, default=0.03, help="force, relative")
    ap.add_argument("--keep", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    cfg = yaml.safe_load((ROOT / "examples" / "flight-sitl.yaml").read_text())
    cfg.update({"odometry_hz": args.odometry_hz, "realtime_priority": args.realtime_priority,
                "wait_for_vehicle_s": 60.0})
    env = {**os.environ, "ROS_DOMAIN_ID": str(100 + os.getpid() % 100)}
    with tempfile.TemporaryDirectory() as tmp:
        d = args.keep or Path(tmp)
        sim = subprocess.run([sys.executable, "-m", "comshift", "simulate", args.plan,
                              "--quiet", "--no-figures", "--force", "--out", str(d / "sim")],
                             env=env, check=True)
        del sim
        sim = json.loads((d / "sim" / "summary.json").read_text())
        runs = []
        with cpu_load(args.load):
            for i in range(args.runs):
                r = judge(one_run(args.plan, cfg, d / f"run{i + 1:02d}", env), sim)
                ok = (r["outcome"] == "complete" and r["plate_ok"]
                      and r["worst_force"] is not None and r["worst_force"] <= args.tolerance)
                r["ok"] = ok
                runs.append(r)
                worst = "-" if r["worst_force"] is None else f"{100 * r['worst_force']:.2f} %"
                print(f"run {i + 1:2d}: {r['outcome']}, plate "
                      f"{'at each goal' if r['plate_ok'] else 'SHORT or none'}, worst force "
                      f"{worst}, {r['deadline_misses']} deadline misses, cycle {r['cycle']}"
                      + ("" if ok else f"  <- {r['reason']}"), flush=True)
    n_ok = sum(r["ok"] for r in runs)
    print(f"{n_ok} of {len(runs)} complete with the plate at each goal and every pushing phase "
          f"within {100 * args.tolerance:g} % of simulate (load {args.load}, load average "
          f"{os.getloadavg()[0]:.1f})")
    if args.out:
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()},
                                        "runs": runs, "complete": n_ok}, indent=2) + "\n")
    return 0 if n_ok == len(runs) else 1


if __name__ == "__main__":
    sys.exit(main())
