"""Run the speed benchmarks and store their JSON beside this script.

Usage (from the repository root, in the project's environment)::

    python benchmarks/run.py            # full: push 124 s, batches up to N = 10,000
    python benchmarks/run.py --quick    # well under a minute

It calls :func:`comshift.bench.run_benchmarks` (the same as ``comshift bench --json``), prints
the summary table of ``comshift bench`` and writes ``benchmarks/results/<host>-<date>.json``.
The JSON keys are documented in ``src/comshift/bench.py``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
from pathlib import Path

from comshift.bench import run_benchmarks


def main() -> None:
    """Run, print the targets, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--out", type=Path, help="output file (default: benchmarks/results/...)")
    args = ap.parse_args()
    out = run_benchmarks(quick=args.quick)
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
    path = args.out or Path(__file__).parent / "results" / f"{platform.node()}-{stamp}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    for key, t in out["targets"].items():
        value = "-" if t["value"] is None else f"{t['value']:.4g}"
        state = {True: "met", False: "MISSED", None: "not measured"}[t["met"]]
        print(f"{key:45s} {value:>10s}  {t['target']:>10s}  {state}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
