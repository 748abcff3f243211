"""Start-up of ``comshift simulate push --no-figures``: its wall time less the loop it reports.

Usage (from the repository root, in the project's environment)::

    python benchmarks/startup.py [--repeat 7] [--against OTHER/src] [--out FILE.json]

Runs, ``--repeat`` times and interleaved (a change of the machine's speed hits every command
alike), each in a fresh interpreter:

* ``simulate``: ``python -m comshift simulate push --no-figures --quiet --force --out TMP`` with
  this checkout's ``src`` on ``PYTHONPATH``; its wall time, the loop's wall time it reports
  (``summary.json``: ``wall_time_s``, from the loop's first step to its last) and their
  difference, the start-up and the writing (imports, parameter validation, Numba's start-up and
  the cached kernels' loading, the MuJoCo model, the log table, the summary, the observer and
  the files);
* ``bare``: a Python script that loads the very MJCF the run steps (the run's MuJoCo model saved
  by ``mujoco.mj_saveLastXML``: platform, wall, contact sensor, time step), resets it to its
  ``hover`` keyframe and calls ``mujoco.mj_step`` as many times as the run stepped its physics
  (the scenario's duration x its physics rate); its wall time and its stepping time;
* with ``--against DIR``: the ``simulate`` command of another source tree (``DIR`` on
  ``PYTHONPATH``, e.g. ``git worktree add /tmp/prev main`` then ``/tmp/prev/src``).

Each sample also records the command's CPU time (user + system, both of ``simulate``'s
threads), less sensitive than wall time to other work on the machine. One warm-up run of each
tree first (bytecode and Numba's cache: the first command after a change of the sources compiles
the kernels, about 30 s). Prints medians and ranges and writes a JSON (default
``benchmarks/results/startup-STAMP.json``) with every sample, the load average before and after,
the versions and, with ``--against``, the differences of each repeat (against less this). The
figures of the start-up issue: ``simulate`` wall less loop (at most 0.7 s on the quiet
development machine) and ``simulate / bare`` (at most 1.6).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BARE = """
import sys, time
import mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1])
d = mujoco.MjData(m)
mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
t0 = time.perf_counter()
for _ in range(int(sys.argv[2])):
    mujoco.mj_step(m, d)
print(time.perf_counter() - t0)
"""


def export_scene(src: Path, xml: Path) -> int:
    """Save the MuJoCo model ``simulate push`` steps to ``xml``; its physics steps per run."""
    code = (
        "import sys, mujoco\n"
        "from comshift.scenarios import load_scenario\n"
        "from comshift.sim.setup import make_plant, resolve\n"
        "s = resolve(load_scenario('push'))\n"
        "rate = s.scenario.physics_rate_hz\n"
        "p = make_plant(s, 1.0 / rate)\n"
        "mujoco.mj_saveLastXML(sys.argv[1], p.model)\n"
        "print(round(s.scenario.duration_s * rate))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(xml)], check=True, text=True,
                         capture_output=True, env=_env(src))
    return int(out.stdout.split()[-1])


def _env(src: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(src)}


def _simulate(src: Path, out: Path) -> dict[str, float]:
    cmd = [sys.executable, "-m", "comshift", "simulate", "push", "--no-figures", "--quiet",
           "--force", "--out", str(out)]
    c0, t0 = _cpu(), time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=_env(src))
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    s = json.loads((out / "summary.json").read_text())
    if s["outcome"] != "complete":
        raise SystemExit(f"{src}: simulate push ended {s['outcome']}")
    return {"wall_s": wall, "loop_s": s["wall_time_s"], "startup_s": wall - s["wall_time_s"],
            "cpu_s": cpu, "sim_time_s": s["sim_time_s"]}


def _bare(xml: Path, steps: int) -> dict[str, float]:
    c0, t0 = _cpu(), time.perf_counter()
    out = subprocess.run([sys.executable, "-c", BARE, str(xml), str(steps)], check=True,
                         text=True, capture_output=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    return {"wall_s": wall, "loop_s": float(out.stdout.split()[-1]), "cpu_s": cpu}


def _cpu() -> float:
    """CPU time (user + system) of the finished child processes so far [s]."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _stats(samples: list[float]) -> dict[str, float]:
    return {"median": statistics.median(samples), "min": min(samples), "max": max(samples)}


def _commit(src: Path) -> str | None:
    try:
        return subprocess.run(["git", "-C", str(src), "rev-parse", "--short", "HEAD"],
                              check=True, text=True, capture_output=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main() -> None:
    """Time the commands, print the figures and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--against", type=Path, metavar="DIR",
                    help="another tree's src folder to time alternately")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    trees = {"this": ROOT / "src"}
    if args.against is not None:
        if not (args.against / "comshift" / "__init__.py").is_file():
            raise SystemExit(f"--against {args.against}: not a src folder holding comshift/")
        trees["against"] = args.against.resolve()
    load_before = os.getloadavg()
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    bare: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "scene.xml"
        steps = export_scene(trees["this"], xml)
        for name, src in trees.items():  # bytecode, Numba's cache
            _simulate(src, Path(tmp) / name)
        for _ in range(args.repeat):
            for name, src in trees.items():
                runs[name].append(_simulate(src, Path(tmp) / name))
            bare.append(_bare(xml, steps))
    load_after = os.getloadavg()
    bare_wall = statistics.median(b["wall_s"] for b in bare)
    result: dict = {
        "command": "python -m comshift simulate push --no-figures --quiet --force --out TMP",
        "bare_script": BARE.strip(),
        "physics_steps": steps,
        "repeat": args.repeat,
        "loadavg_before": load_before,
        "loadavg_after": load_after,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        "versions": {p: version(p) for p in ("numba", "mujoco", "numpy", "pandas", "pyarrow",
                                             "scipy", "pydantic")},
        "bare": {"samples": bare, **{k: _stats([b[k] for b in bare])
                                     for k in ("wall_s", "loop_s", "cpu_s")}},
        "trees": {},
        "stamp_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    for name, src in trees.items():
        rs = runs[name]
        result["trees"][name] = {
            "src": str(src), "commit": _commit(src), "samples": rs,
            **{k: _stats([r[k] for r in rs]) for k in ("wall_s", "loop_s", "startup_s", "cpu_s")},
            "ratio_to_bare": _stats([r["wall_s"] / b["wall_s"]
                                     for r, b in zip(rs, bare, strict=True)]),
            "ratio_median_to_bare_median": statistics.median(r["wall_s"] for r in rs) / bare_wall,
        }
    if "against" in runs:  # paired by repeat: the same minutes of the machine
        result["against_less_this"] = {
            k: _stats([a[k] - t[k] for a, t in zip(runs["against"], runs["this"], strict=True)])
            for k in ("wall_s", "startup_s", "cpu_s")}
    b = result["bare"]
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
          f"{steps} physics steps")
    print(f"{'bare MuJoCo script':24s} wall {b['wall_s']['median']:6.3f} s "
          f"({b['wall_s']['min']:.3f}-{b['wall_s']['max']:.3f}), stepping "
          f"{b['loop_s']['median']:.3f} s, CPU {b['cpu_s']['median']:.2f} s")
    for name, t in result["trees"].items():
        print(f"{name + ' ' + str(t['commit']):24s} wall {t['wall_s']['median']:6.3f} s "
              f"({t['wall_s']['min']:.3f}-{t['wall_s']['max']:.3f}), loop "
              f"{t['loop_s']['median']:.3f} s, wall - loop {t['startup_s']['median']:.3f} s "
              f"({t['startup_s']['min']:.3f}-{t['startup_s']['max']:.3f}), / bare "
              f"{t['ratio_to_bare']['median']:.2f} ({t['ratio_to_bare']['min']:.2f}-"
              f"{t['ratio_to_bare']['max']:.2f}), CPU {t['cpu_s']['median']:.2f} s")
    for k, v in result.get("against_less_this", {}).items():
        print(f"against - this, paired, {k}: median {v['median']:.3f} ({v['min']:.3f} to "
              f"{v['max']:.3f})")
    out = args.out or ROOT / "benchmarks" / "results" / (
        "startup-" + time.strftime("%Y%m%dT%H%MZ", time.gmtime()) + ".json")
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
