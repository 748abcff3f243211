"""End-to-end wall time of whole commands, timed from outside, against MuJoCo stepped bare.

Usage (from the repository root, in the project's environment)::

    python benchmarks/e2e.py [--repeat 5] [--out FILE.json]

Times, each ``--repeat`` times (median and all samples reported), with start-up, kernel loading,
logging, the observer and writing included:

* ``simulate_push``: ``comshift simulate push --quiet --out TMP`` (MuJoCo, 124 s simulated);
* ``bare_mujoco``: a Python script that loads the exported MJCF of the same platform and wall
  (``comshift export-mjcf``) and calls ``mujoco.mj_step`` 124,000 times with hover thrusts:
  the floor any MuJoCo closed loop of this scenario stands on;
* ``help``: ``comshift --help``.

The ratio ``simulate_push / bare_mujoco`` is the figure of the speed issue (at most 1.6).
"""

from __future__ import annotations

import argparse
import json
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


def _time(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    """Time the commands and print a table (and write JSON with ``--out``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        xml = str(Path(tmp) / "scene.xml")
        subprocess.run(["comshift", "export-mjcf", "--out", xml, "--wall-x", "1.0"], check=True,
                       stdout=subprocess.DEVNULL)
        bare = [sys.executable, "-c", BARE.format(xml=xml)]
        sim = ["comshift", "simulate", "push", "--quiet", "--out", str(Path(tmp) / "run")]
        sim_force = [*sim, "--force"]
        _time(sim)  # compile or load the kernels once (the first command after an install)
        samples: dict[str, list[float]] = {"simulate_push": [], "bare_mujoco": [], "help": []}
        for _ in range(args.repeat):  # interleaved, so a load change hits both
            samples["simulate_push"].append(_time(sim_force if _has_force() else sim))
            samples["bare_mujoco"].append(_time(bare))
            samples["help"].append(_time(["comshift", "--help"]))
    med = {k: statistics.median(v) for k, v in samples.items()}
    out = {"median_s": med, "samples_s": samples,
           "ratio_simulate_to_bare": med["simulate_push"] / med["bare_mujoco"]}
    for k, v in med.items():
        print(f"{k:15s} median {v:7.3f} s   samples {', '.join(f'{x:.3f}' for x in samples[k])}")
    print(f"simulate push / bare MuJoCo: {out['ratio_simulate_to_bare']:.2f}")
    if args.out:
        args.out.write_text(json.dumps(out, indent=2) + "\n")


def _has_force() -> bool:
    res = subprocess.run(["comshift", "simulate", "--help"], capture_output=True, text=True)
    return "--force" in res.stdout


if __name__ == "__main__":
    main()
