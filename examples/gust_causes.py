"""The fault matrix's sideways gust, rerun with one suspected cause removed at a time.

Why the 10 N gust at O_B flips the pushing vehicle (issue 24).

The fault matrix's gust (``studies/faults.yaml``: 10 N along +y_W at O_B for 0.5 s) at two of
its moments of Scenario 1 (fast form): 0.5 s after the fault-free run's first contact and 3 s
into the full push at dp 1.2 m. Variants of the platform, on the plant and the controller alike:

* ``paper``: the paper's gains, 12 N rotors (the matrix's cell);
* ``yaw_gain_x4``: the yaw attitude gains K_R,z and K_w,z four times the paper's;
* ``lateral_x4``: the lateral impedance K_y four times, its damping D_y twice (the same
  damping ratio);
* ``rotors_unsaturated``: Omega_max doubled (four times the thrust), so the rotor box never
  binds;
* ``all_three``: the three together.

Per run: the outcome and when, the largest yaw and roll [deg] and sideways drift of O_B [m]
within 3 s of the gust, the share of that window with the allocation saturated, the push force
kept over it (mean, against the fault-free run's).

    PYTHONPATH=src python examples/gust_causes.py [--engine mujoco|reference] [--gust-n F]
        [--variants A,B] [--out F]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from comshift.params import load_params
from comshift.scenarios import load_scenario
from comshift.sim.faults import schedule
from comshift.sim.run import run
from comshift.sim.setup import resolve
from comshift.sweep.faults import cells, first_contact_s, load_fault_study

STUDY = "studies/faults.yaml"
MOMENTS = ("contact", "full_push")
WINDOW_S = 3.0


def variants() -> dict[str, dict[str, Any]]:
    """The parameter sets of each variant (``params.`` keys: plant and controller alike)."""
    p = load_params()
    c = p.control

    def yaw(f: float) -> dict[str, Any]:
        return {"params.control.K_R": [c.K_R[0], c.K_R[1], f * c.K_R[2]],
                "params.control.K_w": [c.K_w[0], c.K_w[1], f * c.K_w[2]]}

    def lateral(f: float) -> dict[str, Any]:
        return {"params.control.K_p": [c.K_p[0], f * c.K_p[1], c.K_p[2]],
                "params.control.D": [c.D[0], math.sqrt(f) * c.D[1], c.D[2]]}

    box = {"params.rotor.omega_max_rad_s": 2 * p.rotor.omega_max_rad_s}
    return {"paper": {}, "yaw_gain_x4": yaw(4), "yaw_gain_x10": yaw(10),
            "lateral_x2": lateral(2), "lateral_x4": lateral(4), "rotors_unsaturated": box,
            "friction_1.0": {"params.contact.friction": 1.0},
            "yaw_x4_lateral_x2_box": {**yaw(4), **lateral(2), **box}}


def gust_metrics(res: Any, t0: float, f_ref: float) -> dict[str, Any]:
    """What a run did within :data:`WINDOW_S` of the gust starting at ``t0`` [s].

    ``f_ref``: the fault-free run's mean push over the same window [N].
    """
    log, s = res.log, res.summary
    t = log.t_s.to_numpy()
    w = (t >= t0) & (t < t0 + WINDOW_S)
    if not w.any():  # the run ended before the gust
        return {"outcome": s["outcome"], "outcome_after_s": s.get("outcome_time_s", 0.0) - t0,
                "push_ref_N": f_ref}
    before = int(np.searchsorted(t, t0)) - 1
    yaw = np.degrees(log.rpy_WB_yaw_rad.to_numpy()[w] - log.rpy_WB_yaw_rad.to_numpy()[before])
    y = log.p_WB_W_y_m.to_numpy()
    return {"outcome": s["outcome"],
            "outcome_after_s": (None if s.get("outcome_time_s") is None
                                or s["outcome"] == "complete" else s["outcome_time_s"] - t0),
            "max_yaw_deg": float(np.max(np.abs(yaw))) if yaw.size else math.nan,
            "max_roll_deg": float(np.degrees(np.max(np.abs(log.rpy_WB_roll_rad.to_numpy()[w])))),
            "max_drift_y_m": float(np.max(np.abs(y[w] - y[before]))),
            "saturated_share": float(np.mean(log.rotor_saturated.to_numpy()[w] > 0.5)),
            "rotor_at_zero_share": float(np.mean(np.min(log[[f"omega_cmd_{i}_rad_s" for i in
                                                                range(1, 9)]].to_numpy()[w],
                                                            axis=1) < 1.0)),
            "sliding_share": _sliding_share(log, w, res.setup.plant_params.contact.friction),
            "push_kept_N": float(np.mean(log.f_n_N.to_numpy()[w])), "push_ref_N": f_ref}


def _sliding_share(log: Any, w: np.ndarray, mu: float) -> float:
    """The share of the window in contact with the tip's friction at its limit [-]."""
    f = log[["f_C_W_x_N", "f_C_W_y_N", "f_C_W_z_N"]].to_numpy()[w]
    fn = log.f_n_N.to_numpy()[w]
    touch = log.in_contact.to_numpy()[w] > 0.5
    ft = np.hypot(f[:, 1], f[:, 2])  # the wall's normal is x_W here
    return float(np.mean(touch & (ft >= 0.98 * mu * fn)))


def main() -> None:
    """Run the fault-free reference, then every variant at every moment; print JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", default="mujoco", choices=("mujoco", "reference"))
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--gust-n", type=float, default=0.0,
                    help="the gust's size [N] (default: the study's, 10 N)")
    ap.add_argument("--variants", help="comma-separated names (default: all)")
    args = ap.parse_args()
    chosen = variants()
    if args.variants:
        chosen = {k: chosen[k] for k in args.variants.split(",")}
    t_start = time.perf_counter()
    study = load_fault_study(STUDY)
    scn = load_scenario(study.scenario)
    out: dict[str, Any] = {"engine": args.engine, "study": STUDY, "gust_n": args.gust_n or 10.0,
                           "runs": {}}
    for name, sets in chosen.items():
        free = run(resolve(scn, engine=args.engine, seed=study.seed, sets=sets), observer=False)
        t_c = first_contact_s(free.log)
        gust = [c for c in cells(study, scn, t_contact_s=t_c)
                if c.spec.kind == "force" and c.spec.at != "tip" and c.moment in MOMENTS]
        for cell in gust:
            spec = cell.spec
            if args.gust_n:
                f = np.asarray(spec.f_W_N, float)
                spec = spec.model_copy(update={"f_W_N": tuple(args.gust_n * f
                                                               / np.linalg.norm(f))})
            fscn = scn.model_copy(update={"faults": [spec]})
            t0 = schedule(fscn)[0].t_start_s
            tf = free.log.t_s.to_numpy()
            fw = (tf >= t0) & (tf < t0 + WINDOW_S)
            f_ref = float(np.mean(free.log.f_n_N.to_numpy()[fw])) if fw.any() else math.nan
            res = run(resolve(fscn, engine=args.engine, seed=study.seed, sets=sets),
                      observer=False)
            row = {"sets": sets, "t_gust_s": t0, "fault_free_outcome": free.summary["outcome"],
                   **gust_metrics(res, t0, f_ref)}
            out["runs"][f"{name}/{cell.moment}"] = row
            print(f"{name:20s} {cell.moment:10s} {row['outcome']:10s} (fault-free "
                  f"{row['fault_free_outcome']}) "
                  + (f"yaw {row['max_yaw_deg']:6.1f} deg roll {row['max_roll_deg']:5.1f} deg "
                     f"drift {row['max_drift_y_m']:.3f} m sat "
                     f"{100 * row['saturated_share']:.0f} % zero "
                     f"{100 * row['rotor_at_zero_share']:.0f} % slide "
                     f"{100 * row['sliding_share']:.0f} % push {row['push_kept_N']:.1f}/"
                     f"{f_ref:.1f} N" if "max_yaw_deg" in row else "ended before the gust"),
                  flush=True)
    out["wall_s"] = time.perf_counter() - t_start
    print(f"{out['wall_s']:.0f} s")
    if args.out:
        from comshift.sim.summary import atomic_write_text

        atomic_write_text(args.out, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
