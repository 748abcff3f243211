"""``comshift bench [--json] [--quick]``: speed benchmarks of the controller and the loops."""

from __future__ import annotations

import argparse

from comshift.cli._common import format_table, print_json


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` command."""
    p = sub.add_parser(
        "bench",
        help="measure the control step, closed-loop real-time factors and batched throughput",
        description=(
            "Time one interaction-mode control step, the push scenario in closed loop on MuJoCo "
            "(with MuJoCo's own rate on the same trajectory) and on the reference plant, and "
            "batched closed loops at N = 1 .. 10,000 vehicles. --quick shortens the push (48 s "
            "instead of 124 s simulated) and stops the batches at N = 1,000."
        ),
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--quick", action="store_true", help="shorter runs (well under a minute)")
    p.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    from comshift.bench import run_benchmarks

    out = run_benchmarks(quick=args.quick)
    if args.json:
        print_json(out)
        return 0
    c, mj, ref = out["control_step"], out["mujoco"], out["reference"]
    print(f"control step (interaction): median {c['median_us']:.1f} us, p99 {c['p99_us']:.1f} us"
          f" through Controller.step; on packed rows (step_rows): median "
          f"{c['rows_median_us']:.1f} us, p99 {c['rows_p99_us']:.1f} us")
    print(f"{mj['scenario']} on MuJoCo: real-time factor {mj['real_time_factor']:.0f}, MuJoCo "
          f"alone {mj['raw_real_time_factor']:.0f} ({mj['raw_steps_per_s']:.0f} steps/s), "
          f"ratio {mj['ratio']:.2f}; in contact throughout: {mj['contact_real_time_factor']:.0f}"
          f" (ratio {mj['contact']['ratio']:.2f})")
    print(f"{ref['scenario']} on the reference plant: real-time factor "
          f"{ref['real_time_factor']:.0f}")
    rows = []
    for engine in ("reference", "mujoco"):
        for r in out["batch"][engine]:
            rows.append((engine, r["n"], f"{r['vehicle_steps_per_s']:.3g}", r["sim_time_s"],
                         r["complete_fraction"]))
    print(format_table(["batch", "N", "vehicle_steps_per_s", "sim_time_s", "complete"], rows))
    if out["gym"]["reference"] is not None:
        rows = []
        for engine in ("reference", "mujoco"):
            batch = {r["n"]: r["vehicle_steps_per_s"] for r in out["batch"][engine]}
            for r in out["gym"][engine] or []:
                raw = batch.get(r["n"])
                rows.append((engine, r["n"], f"{r['env_steps_per_s']:.3g}",
                             f"{r['vehicle_steps_per_s']:.3g}",
                             f"{raw:.3g}" if raw else "-",
                             f"{r['vehicle_steps_per_s'] / raw:.2f}" if raw else "-",
                             r["steps"], f"{r['reset_s']:.2f}"))
        print(format_table(["vector env", "N", "env_steps_per_s", "vehicle_steps_per_s",
                            "batch vehicle_steps_per_s", "vs batch", "steps", "reset_s"], rows))
        if out["machine"]["quick"]:
            print("(--quick: N stops at 1,000 on both plants; the full run adds N = 10,000)")
    rows = [(k, f"{v['value']:.4g}" if v["value"] is not None else "-", v["target"],
             {True: "met", False: "MISSED", None: "not measured"}[v["met"]])
            for k, v in out["targets"].items()]
    print(format_table(["target", "value", "goal", ""], rows))
    return 0
