"""End-to-end wall time of whole commands, timed from outside, against MuJoCo stepped bare.

Usage (from the repository root, in the project's environment)::

    python benchmarks/e2e.py [--repeat 5] [--against OTHER/src] [--out FILE.json]

Times, each ``--repeat`` times, interleaved so that a change of the machine's speed hits every
command alike (median and all samples reported), with start-up, kernel loading, logging, the
observer and writing included:

* ``simulate_push``: ``python -m comshift simulate push --quiet --force --out TMP`` (MuJoCo,
  124 s simulated, ``figures.png`` included); ``simulate_push_no_figures``: the same with
  ``--no-figures``;
* ``bare_mujoco``: a Python script that loads the exported MJCF of the same platform and wall
  (``comshift export-mjcf``) and calls ``mujoco.mj_step`` 124,000 times with hover thrusts:
  the floor any MuJoCo closed loop of this scenario stands on;
* ``help``: ``comshift --help``.

``--against DIR`` times the two ``simulate`` commands of another source tree too (``DIR`` on
``PYTHONPATH``, e.g. a ``git worktree`` of an earlier commit's ``src``), alternated with this one.
The ratio ``simulate_push / bare_mujoco`` is the figure of the speed issue (at most 1.6).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BARE = """
import mujoco, numpy as np
m = mujoco.MjModel.from_xml_path({xml!r})
d = mujoco.MjData(m)
mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
for _ in range(124000):
    mujoco.mj_step(m, d)
print(d.time)
"""


def _time(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def main() -> None:
    """Time the commands and print a table (and write JSON with ``--out``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--against", type=Path, metavar="DIR",
                    help="another tree's src folder to time alternately")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    trees: dict[str, dict[str, str] | None] = {"": None}
    if args.against is not None:
        if not (args.against / "comshift" / "__init__.py").is_file():
            raise SystemExit(f"--against {args.against}: not a src folder holding comshift/")
        env = {**os.environ, "PYTHONPATH": str(args.against.resolve())}
        trees["against_"] = env
    samples: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        xml = str(Path(tmp) / "scene.xml")
        subprocess.run(["comshift", "export-mjcf", "--out", xml, "--wall-x", "1.0"], check=True,
                       stdout=subprocess.DEVNULL)
        bare = [sys.executable, "-c", BARE.format(xml=xml)]
        sim = [sys.executable, "-m", "comshift", "simulate", "push", "--quiet", "--force",
               "--out", str(Path(tmp) / "run")]
        for env in trees.values():
            _time(sim, env)  # compile or load the kernels once (the first command after an install)
        for _ in range(args.repeat):
            for prefix, env in trees.items():
                samples.setdefault(prefix + "simulate_push", []).append(_time(sim, env))
                samples.setdefault(prefix + "simulate_push_no_figures", []).append(
                    _time([*sim, "--no-figures"], env))
            samples.setdefault("bare_mujoco", []).append(_time(bare))
            samples.setdefault("help", []).append(_time(["comshift", "--help"]))
    med = {k: statistics.median(v) for k, v in samples.items()}
    ratios = {k: v / med["bare_mujoco"] for k, v in med.items() if "simulate" in k}
    out = {"median_s": med, "samples_s": samples, "ratio_to_bare": ratios,
           "ratio_simulate_to_bare": ratios["simulate_push"], "against": str(args.against)}
    for k, v in med.items():
        print(f"{k:33s} median {v:7.3f} s   samples {', '.join(f'{x:.3f}' for x in samples[k])}")
    for k, r in ratios.items():
        print(f"{k} / bare MuJoCo: {r:.2f}")
    if args.out:
        args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
