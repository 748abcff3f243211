"""The paper's force estimate under one shared thrust model and under a mixed one (issue 24).

Prints, as JSON, :func:`comshift.report.reproduce.pipeline_reading` (the dp = 0.8 m push of
``sensitivity-v1`` with the plant's lower rotors at eta = 0.85, read by the stand-coefficient
estimate, with the controller sharing the stand's model and with a controller that knows eta)
and :func:`comshift.report.reproduce.offset_fits` (the paper's seven readings against the
consistent estimate K_x dp / (1 + K_x / k), one gain and one set-point offset fitted to
Scenario 1's plate-at-0.18 m readings). What ``comshift reproduce`` writes in its report's
force-estimate item, without the rest of the report:

    PYTHONPATH=src python examples/force_estimate_models.py [--engine reference|mujoco]
"""

from __future__ import annotations

import argparse
import json
import time

from comshift.params import load_params
from comshift.report.reproduce import offset_fits, pipeline_reading
from comshift.sim.summary import jsonable


def main() -> None:
    """Run both thrust models, fit the paper's readings, print JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", default="reference", choices=("reference", "mujoco"))
    ap.add_argument("--params", help="platform file (default: the bundled one)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out = {"pipeline": pipeline_reading(args.engine, fast=False, smoke=False,
                                        params_file=args.params),
           "fits": offset_fits(load_params(args.params))}
    out["wall_s"] = time.perf_counter() - t0
    print(json.dumps(jsonable(out), indent=1))


if __name__ == "__main__":
    main()
