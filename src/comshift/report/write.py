"""Write ``report.md`` and ``report.html`` from the results of :func:`reproduce`.

The report is built as a list of blocks (heading, paragraph, list, table, figure) rendered twice:
to Markdown (figures as relative links into ``figures/``) and to a self-contained HTML page
(figures embedded as base64 PNG, so it opens in a browser with no server).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
from pathlib import Path
from typing import Any

from comshift.text import cell_text as _f  # table cells and numbers in the text

Block = tuple[Any, ...]


def blocks(data: dict[str, Any]) -> list[Block]:
    """The report's content as blocks; every number comes from ``data`` (results.json)."""
    fast = data["fast"]
    mode = "FAST FORM (shortened holds, plate at 10 mm/s)" if fast else "default (paper timing)"
    b: list[Block] = [
        ("h1", "comshift: the paper's experiments re-run in simulation"),
        ("p", f"Engine **{data['engine']}**, mode **{mode}**, comshift {data['comshift_version']}, "
              f"written {_dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}. Paper: Hui "
              "et al., *Dynamic Center-of-Mass Displacement in Aerial Manipulation*. Parameters: "
              + _params_text(data) + "; nothing was tuned to match the paper's numbers."),
    ]
    if data.get("smoke"):
        b.append(("p", "**SMOKE TEST: every phase cut to 1 s. These numbers test the pipeline, "
                       "not the physics.**"))
    if fast:
        b.append(("p", "**These are FAST-FORM results**: holds are shorter and the plate moves "
                       "ten times faster than the paper's lead screw. Use `comshift reproduce` "
                       "without `--fast` for the paper's timing."))
    b.append(("h2", "Stages"))
    b.append(("p", "\"ran\" says that a stage ran to its end without an error, not that its "
                   "numbers agree with the paper's: the sections below compare them."))
    b.append(("table", ["stage", "ran", "seconds", "message"],
              [[s["name"], _f(s["ok"]), _f(s["seconds"], 1), s["message"] or ""]
               for s in data["stages"]]))

    w = data.get("wrench")
    b.append(("h2", "1. Wrench analysis (figure force_com)"))
    if w:
        b.append(("p", f"With G0 = 30 N, T2 = 20 N: f_c = {_f(w['f_c_at_r_l_0.5_N'])} N at "
                       f"r_l = 0.5 (paper: 13 N, '0.65 T2'), {_f(w['f_c_at_r_l_0_N'])} N at "
                       f"r_l = 0 (paper: T2 = 20 N), and 0 N from r_l = "
                       f"{_f(w['r_l_zero_force'], 3)} on (paper: 'near zero around 0.7'; the "
                       "closed form gives exactly T2/G0 = 2/3)."))
        b.append(("img", data["figures"]["force_com"], "f_c and f_g against r_l"))
    else:
        b.append(("p", "Stage failed; see the stage table."))

    b.append(("h2", "2. Free flight (figures real_tests_lin and real_tests_att)"))
    tr = data.get("tracking")
    if tr:
        b.append(("p", f"Scenario `{tr['scenario']}`, outcome **{tr['outcome']}**. Set points "
                       "dashed, response solid. Desired roll comes from eq. desired_roll; pitch "
                       "and yaw are commanded while hovering."))
        b.append(("img", data["figures"]["real_tests_lin"], "position tracking"))
        b.append(("img", data["figures"]["real_tests_att"], "attitude tracking"))
        b.append(("table", ["phase", "pos RMSE [m]", "att RMSE [rad]", "final pos err [m]",
                            "final pitch err [deg]", "final yaw err [deg]"],
                  [[k, _f(v["pos_rmse_m"], 4), _f(v["att_rmse_rad"], 4),
                    _f(v["final_pos_error_m"], 4), _f(v["final_pitch_error_deg"], 2),
                    _f(v["final_yaw_error_deg"], 2)] for k, v in tr["phases"].items()]))
    else:
        b.append(("p", "Stage failed; see the stage table."))

    b.append(("h2", "3. Pushing: Scenario 1 and Scenario 2 (figure reaction)"))
    for key in ("scenario1", "scenario2"):
        s = data["scenarios"].get(key)
        if s:
            b.append(("p", f"{key}: `{s['scenario']}` ended **{s['outcome']}** "
                           f"({s['outcome_message']}); {_f(s['sim_time_s'], 0)} s simulated in "
                           f"{_f(s['wall_time_s'], 1)} s."))
    if "reaction" in data["figures"]:
        b.append(("img", data["figures"]["reaction"],
                  "plate position, set-point depth and push force (true and estimated), one "
                  "column per scenario; the bottom row zoomed on the first contact"))
    rows = data.get("forces", [])
    if rows:
        b.append(("p", "Steady push force over the settled part of each phase (the phase's "
                       "second half, or after its stated settling time), the wrench observer's "
                       "estimate over the same window, the impedance prediction "
                       "K_x dp / (1 + K_x / k_foam) and the paper's value."))
        b.append(("table", ["scenario", "phase", "dp [m]", "plate [m]", "sim mean [N]",
                            "sim std [N]", "sim peak [N]", "estimated [N]", "K dp [N]",
                            "paper [N]", "sim - paper [N]", "note"],
                  [[r["scenario"], r["phase"], _f(r["dp_m"], 1), _f(r["plate_l_m"], 3),
                    _f(r["f_sim_mean_N"]), _f(r["f_sim_std_N"]), _f(r["f_sim_max_N"]),
                    _f(r["f_est_mean_N"]), _f(r["f_impedance_N"]), _f(r["f_paper_N"], 0),
                    _f(r["difference_N"]), r["note"]] for r in rows]))
        b.append(("img", data["figures"]["forces"], "simulated against measured push force"))
    b += identified_blocks(data.get("identified"))

    b.append(("h2", "4. Force comparison factor h_f"))
    hf = data.get("hf", [])
    if hf:
        b.append(("p", "h_f = f_p / (9.8 m0 n_t). Simulated rows use the largest steady push "
                       "force of a stable phase (contact held, force std below 10 % of its mean)."
                       " The paper prints 0.76 for s3, whose formula gives 0.765."))
        b.append(("table", ["system", "source", "mass [kg]", "DoF", "n_t", "f_p [N]", "h_f",
                            "paper h_f"],
                  [[r["system"], r["source"], _f(r["mass_kg"]), r["dof"], r["n_tilt"],
                    _f(r["f_p_N"], 1), _f(r["h_f"], 3), _f(r["h_f_paper"])] for r in hf]))
    b += differences(data)
    return b


def _outcome(r: dict[str, Any]) -> str:
    """A rerun's outcome; an ``error`` with what went wrong (the run could not be set up)."""
    if r.get("outcome") == "error" and r.get("error"):
        return f"error: {r['error']}"
    return str(r.get("outcome"))


def _params_text(data: dict[str, Any]) -> str:
    """Which platform the report's parameters describe (the header's words)."""
    pl = data.get("platform") or {}
    pfile = (data.get("provenance") or {}).get("params_file") or pl.get("params_file")
    if not pfile:
        return ("the bundled default platform (paper values plus the assumed values of "
                "comshift's docs/conventions.md)")
    n = len(pl.get("differences") or [])
    return (f"your platform `{pl.get('name', '?')}` from `{pfile}` over the bundled default "
            f"({n} values differ from the paper's prototype: section Platform)")


def identified_blocks(idt: dict[str, Any] | None) -> list[Block]:
    """Scenario 1 and 2 with the identified unknowns beside the bundled assumptions."""
    if not idt:
        return []
    b: list[Block] = [("p", "**The paper's contrast with the identified unknowns "
                            "(comshift analyze identify).**")]
    ch = idt["chosen"]
    texts = idt["observation_text"]
    fit = idt["fit"]
    passed = [o for o, ok in idt["passes"].items() if ok]
    failed = [o for o, ok in idt["passes"].items() if not ok]
    b.append(("p", f"{idt['n_sets']} sets of the unknowns (fast grid, reference fleet kernels) "
                   f"were run through the paper's experiments; {idt['n_consistent']} pass every "
                   "observation. Chosen (the best force fit among the sets passing the most "
                   f"observations; `{idt['platform_file']}`): per-rotor limit "
                   f"{ch['thrust_max_n']:g} N, lower coaxial rotors {ch['coaxial_efficiency']:g}"
                   f", lateral CoM offset {1000 * ch['com_y_m']:g} mm, friction "
                   f"{ch['friction']:g}; it passes {', '.join(passed) or 'none'} and fails "
                   f"{', '.join(failed) or 'none'}."
                   + (f" Force estimate map f_paper = {fit['gain']:.3f} f_est "
                      f"{fit['offset_N']:+.2f} N, largest residual "
                      f"{fit['max_abs_residual_N']:.2f} N." if fit.get("gain") is not None
                      else "")))
    b.append(("table", ["scenario", "phase", "dp [m]", "paper [N]", "bundled f [N]",
                        "bundled peak [N]", "bundled verdict", "identified f [N]",
                        "identified peak [N]", "identified verdict", "paper's note"],
              [[r["scenario"], r["phase"], _f(r["dp_m"], 1), _f(r["f_paper_N"], 0),
                _f(r["bundled_f_N"]), _f(r["bundled_peak_N"]), r["bundled_verdict"] or "-",
                _f(r["identified_f_N"]), _f(r["identified_peak_N"]),
                r["identified_verdict"] or "-", r["note"]] for r in idt["rows"]]))
    items = []
    for ob in idt["never_passed"]:
        items.append(f"**No parameter set explains** `{ob}`: {texts[ob]}.")
    for ob in idt["unexplained_by_best"]:
        if ob not in idt["never_passed"]:
            items.append(f"**Not together with the others:** `{ob}`: {texts[ob]} (some sets "
                         "pass it, none of those passing the most observations).")
    sc = idt.get("static_constraints") or []
    if sc:
        r = sc[0]
        items.append(
            "**Why no rotor limit gives the contrast (statics).** The back rotors carry the push "
            "and the vertical share m g (1 - d/L) / 2: Scenario 1's hold at dp 1.2 m with the "
            f"plate at 0.18 m needs {r['s1_needs_T_max_at_least_N']:.2f} N per back rotor, "
            f"Scenario 2 at dp 0.8 m with the plate at 0 only "
            f"{r['s2_saturates_if_T_max_below_N']:.2f} N (eta 1; "
            + ", ".join(f"eta {x['coaxial_efficiency']:g}: {x['s1_needs_T_max_at_least_N']:.2f}"
                        f" against {x['s2_saturates_if_T_max_below_N']:.2f} N" for x in sc[1:])
            + "). A limit that saturates Scenario 2's top saturates Scenario 1's top first: "
            "the plate lowers the vertical share by less than the deeper set point adds to "
            "the push.")
    for ob in idt["per_observation"]:
        cons = [f"{n} {min(v['values']):g}..{max(v['values']):g}" if v["values"] else
                f"{n} none" for n, v in ob["unknowns"].items() if v["constrains"]]
        items.append(f"`{ob['observation']}` ({ob['passing_sets']} of {idt['n_sets']} sets): "
                     + ("; ".join(cons) if cons else "constrains no unknown on this grid"))
    b.append(("ul", items))
    return b


def differences(data: dict[str, Any]) -> list[Block]:
    """The section on where the simulation and the paper differ, and why (data-driven)."""
    b: list[Block] = [("h2", "5. Where the simulation and the paper differ, and why")]
    rows = data.get("forces", [])
    items = []
    s1 = [r for r in rows if r["scenario"] == "scenario1" and r["f_sim_mean_N"] is not None]
    s2 = [r for r in rows if r["scenario"] == "scenario2" and r["f_sim_mean_N"] is not None]
    if s1 or s2:
        dev = [abs(r["f_sim_mean_N"] - r["f_impedance_N"]) / r["f_impedance_N"]
               for r in s1 + s2 if r["f_impedance_N"]]
        d = [r["difference_N"] for r in s1] or [0.0]
        if dev and max(dev) < 0.03:
            items.append(
                "**Force levels follow the impedance law.** In the simulation the steady push "
                "force equals K_x dp reduced by the foam's compliance (within "
                f"{100 * max(dev):.1f} %) for either CoM position; Scenario 1 differs from the "
                f"paper by {min(d):+.1f} to {max(d):+.1f} N. The selective impedance controller "
                "sets the steady force through K and dp alone; moving the CoM changes how the "
                "thrust is shared, not the force. "
                + _above_text(s1))
        else:
            items.append(
                "**Force levels.** The simulated steady forces depart from the impedance "
                f"prediction K_x dp / (1 + K_x / k) by up to {100 * max(dev or [0]):.0f} %: see "
                "the unstable or saturated phases in the table above.")
    if s2:
        r02 = next((r for r in s2 if r["dp_m"] == 0.2), None)
        if r02 and r02["f_impedance_N"]:
            items.append(_scenario2_text(r02, data.get("impact")))
        r08 = next((r for r in s2 if r["dp_m"] == 0.8), None)
        if r08 and r08["stable"]:
            items.append(
                f"**Scenario 2 at dp = 0.8 m.** The paper saw an impulsive 20 N and a risky "
                f"state; the simulation holds {r08['f_sim_mean_N']:.1f} N with std "
                f"{_f(r08['f_sim_std_N'])} N and contact fraction "
                f"{_f(r08['contact_fraction'])}: with the assumed 12 N rotors and wall friction "
                "the fixed-CoM push is far from any limit.")
        elif r08:
            items.append(
                "**Scenario 2 at dp = 0.8 m** is unstable in the simulation too (contact "
                f"fraction {_f(r08['contact_fraction'])}, force std {_f(r08['f_sim_std_N'])} N, "
                f"peak {_f(r08['f_sim_max_N'])} N), as the paper reports.")
    items += _stability_items(data.get("stability"))
    if items and data.get("figures", {}).get("stability"):
        b.append(("ul", items))
        b.append(("img", data["figures"]["stability"],
                  "linearised push: the critical push force of each mode against plate position"))
        items = []
    items += _estimate_items(data.get("estimate"))
    sens = data.get("sensitivity")
    if sens:
        by = {}
        for r in sens:
            by.setdefault(r["variation"], {})[r["plate_l_m"]] = r
        lines = []
        for label, d in by.items():
            a, c = d.get(0.0), d.get(0.18)
            if a and c:
                lines.append([label, _outcome(a), _f(a["f_mean_N"]), _f(a["f_std_N"], 3),
                              _f(a["stable"]), _outcome(c), _f(c["f_mean_N"]),
                              _f(c["f_std_N"], 3), _f(c["stable"])])
        which = [ln[0] for ln in lines if ln[4] == "no" and ln[8] == "yes"]
        items.append(
            "**What would make the fixed-CoM push fail where the displaced one holds.** A small "
            "set of reruns of the dp = 0.8 m push with the plate at 0 (Scenario 2) and at "
            "0.18 m (Scenario 1), one change at a time (table below). "
            + (f"Only these reproduce the paper's contrast: {', '.join(which)}. "
               if which else "None of the single changes reproduces the paper's contrast. ")
            + _demand_text(data.get("static_demand_dp_0.8")))
        b.append(("ul", items))
        b.append(("table", ["change", "l=0 outcome", "l=0 f [N]", "l=0 std [N]", "l=0 stable",
                            "l=0.18 outcome", "l=0.18 f [N]", "l=0.18 std [N]",
                            "l=0.18 stable"], lines))
        items = []
    env = data.get("envelope")
    if env:
        nom, low = env["nominal"], env["thrust_limit_5.55N"]

        def cap(r: dict[str, Any]) -> str:
            return "infeasible" if r["f_max_N"] is None else f"{r['f_max_N']:.1f} N"

        items.append(
            "**Static envelope (comshift analyze envelope).** Largest steady push without "
            f"friction: {cap(nom[0])} at l = 0 and {cap(nom[-1])} at l = 0.18 m with the assumed "
            f"12 N rotors (binding: {', '.join(nom[0]['binding'])}); with 5.55 N rotors "
            f"{cap(low[0])} and {cap(low[-1])}. The paper's 28 N sits well inside the nominal "
            "envelope: with the assumed rotors its forces are set by the controller, not by "
            "thrust.")
    items.append(
        "**Inertia.** The controller uses the paper's fits I_yy = 0.49 l^2 + 0.0538, "
        "I_zz = 0.52 l^2 + 0.0795; the MuJoCo plant's rigid bodies give slope "
        "m_S (1 - m_S/m) = 0.63 kg (docs/conventions.md, erratum 7). The mismatch is kept as "
        "real model error; the plate moves slowly, so it matters little here.")
    items.append(
        "**Force estimate.** The estimated force is the momentum-based observer run offline on "
        "what the vehicle measured (rotor-speed feedback, encoders, motion capture), as the paper "
        "did, with the controller's rotor model; its bias per phase is in results.json "
        "(`f_est_bias_N`). The paper's own pipeline (stand coefficients on all eight rotors) is "
        "the observer option `thrust_coefficients=stand_coefficients(params)`; see the force "
        "estimate item above.")
    items.append(
        "**Assumed values.** Plate mass 0.8775 kg, W = 0.16 m, L0 = 0.40 m, k_t = 1.2e-5, "
        "k_b/k_t = 0.017 m, Omega_max = 1000 rad/s, motor 0.03 s, servo 0.05 s and 5.5 rad/s, "
        "foam 3000 N/m, 30 N s/m, friction 0.4, motion capture 120 Hz, 0.5 mm, 0.1 deg, 5 ms "
        "(docs/conventions.md; `comshift params show` lists every value and its source).")
    b.append(("ul", items))
    return b


def _above_text(s1: list[dict[str, Any]]) -> str:
    """How far the paper's deepest Scenario 1 point sits above the impedance law."""
    deep = max(s1, key=lambda r: r["dp_m"], default=None)
    if not deep or not deep["f_impedance_N"]:
        return ""
    return (f"The paper's values sit above K_x dp ({deep['f_paper_N']:.0f} N against "
            f"{deep['f_impedance_N']:.1f} N at dp = {deep['dp_m']:g} m), which the impedance law "
            "cannot produce without a position offset, a different effective stiffness or an "
            "estimate whose thrust model is not the controller's (tested below).")


def _scenario2_text(r02: dict[str, Any], imp: dict[str, Any] | None) -> str:
    """Scenario 2's 10 N at dp = 0.2 m against the steady push and the approach transient."""
    text = (f"**Scenario 2 at dp = 0.2 m.** The paper reports {r02['f_paper_N']:.0f} N, "
            f"{r02['f_paper_N'] / r02['f_impedance_N']:.1f} times K_x dp / (1 + K_x / k) = "
            f"{r02['f_impedance_N']:.1f} N; the simulated steady force is "
            f"{_f(r02['f_sim_mean_N'])} N. ")
    if not imp or imp.get("t_contact_s") is None:
        return text + "The approach transient was not measured (no contact in the phase)."
    v, k, m = imp["approach_speed_m_s"], imp["foam_k_N_m"], imp["mass_kg"]
    spring_mass = v * (k * m) ** 0.5
    peak = imp["peak_N"]
    where = ("between the steady force and the impact peak" if r02["f_sim_mean_N"] is not None
             and r02["f_sim_mean_N"] <= r02["f_paper_N"] <= peak else
             "above the impact peak too" if r02["f_paper_N"] > peak else "below the impact peak")
    return text + (
        f"In the approach transient the tip reaches the wall at {v:.3f} m/s (the depth ramp "
        f"moves the set point at {_f(imp['set_point_speed_m_s'], 3)} m/s) and the normal force "
        f"peaks at {peak:.1f} N, {imp['peak_t_s'] - imp['t_contact_s']:.2f} s after first "
        f"contact (a rigid {m:.2f} kg body on the {k:.0f} N/m foam would peak at "
        f"v sqrt(k m) = {spring_mass:.1f} N; the impedance softens it). The paper's value lies "
        f"{where}: a reading taken during the impact, not in the settled push, would explain it.")


def _stability_items(stab: dict[str, Any] | None) -> list[str]:
    """The stability items, from the linearised push (data['stability'])."""
    if not stab:
        return []
    cf, cases = stab["closed_forms_N"], stab["cases"]
    top = stab["forces_N"][-1]

    def crit(key: str, mode: str) -> str:
        """``mode buckles at X N`` in words, for one case."""
        c = cases.get(key)
        if c is None:
            return f"{mode}: not computed"
        v = c["critical_N"].get(mode)
        if v is None:
            return (f"{mode} has no local threshold up to {top:.0f} N (small disturbances "
                    "only)")
        return (f"{mode} is unstable from the grid's first force, {-v:.0f} N" if v < 0
                else f"{mode} buckles at {v:.1f} N")

    impl = cases.get("implemented", {})
    mu = impl.get("friction")
    K_y, x_T = stab.get("K_y_N_m"), stab.get("tip_x_m")
    y, p = _value(cases, "frictionless", "yaw"), _value(cases, "frictionless", "pitch")
    first = ("" if y is None or y < 0 else ": yaw goes first" if p is None or p > y
             else ": pitch goes first")
    pinned = (cf["yaw_static_N"] + K_y * x_T) if K_y is not None and x_T else None
    text = (
        "**Stability of the push (the closed loop linearised about a steady push, `comshift "
        "analyze stability`: sensor delays, actuator lags and the controller as compiled).** "
        f"Reference plant without friction: {crit('frictionless', 'yaw')} (closed form "
        f"(K_R,z + K_I,z) / x_T = {cf['yaw_static_N']:.2f} N, {cf['yaw_routh_N']:.2f} N with the "
        f"integral's c2 share by Routh's criterion), {crit('frictionless', 'pitch')} "
        f"((K_R,y + K_I,y) / x_T = {cf['pitch_static_N']:.2f} N, Routh "
        f"{cf['pitch_routh_N']:.2f} N){first}. An earlier version of this report said "
        "the normal force's pitch stiffness f (L + L0) beats K_R,y above 9.3 N: that drops "
        "K_I's share (the integral of e_w contributes K_I e_R) and misses yaw. As implemented, "
        "the desired-roll step projects F* with the desired theta*, psi*: where friction holds "
        "the tip the rotor force turns with the body and cancels the f x_T moment, leaving "
        "K_R + K_I + K_y x_T^2 with no force threshold (reference plant, "
        f"{stab.get('friction_model', '-')} foam, mu = {_f(mu)}: {crit('implemented', 'yaw')}; "
        f"MuJoCo: {crit('mujoco_implemented', 'yaw')}). Read literally (measured angles) the "
        "force stays fixed in W and the pinned tip only adds K_y x_T^2: "
        f"{crit('measured', 'yaw')} on the reference plant, MuJoCo: "
        f"{crit('mujoco_measured', 'yaw')}"
        + (f", against the closed form (K_R,z + K_I,z + K_y x_T^2) / x_T = {pinned:.2f} N"
           if pinned else "")
        + ". The choice of reading is documented in docs/conventions.md" + (
            "; the implemented one is the stable one." if _value(cases, "mujoco_implemented",
                                                                  "yaw") is None
            and _value(cases, "mujoco_measured", "yaw") is not None else "."))
    out = [text]
    span, k_foam = stab.get("patch_span_m"), stab.get("foam_k_N_m")
    if "patch_frictionless" in cases and span and k_foam and x_T:
        extra = k_foam * span**2 / 4
        out.append(
            f"**Contact patch.** A foam patch of span s = {span:g} m (four corners, a quarter of "
            f"the foam each) adds k s^2 / 4 = {extra:.1f} N m/rad about y_B and z_B: frictionless"
            f", with the measured angles, {crit('patch_frictionless', 'yaw')} (closed form "
            f"(K_R,z + K_I,z + k s^2 / 4) / x_T = {cf['yaw_static_N'] + extra / x_T:.2f} N) and "
            f"{crit('patch_frictionless', 'pitch')} ({cf['pitch_static_N'] + extra / x_T:.2f} "
            "N): the patch decides stable against divergent where it outweighs f x_T.")
    reg = cases.get("regularised", {})
    creep = reg.get("creep_at_20N")
    text2 = (
        "**The former regularised friction did not hold the tip.** Regularised Coulomb friction "
        "(`foam.friction_model: regularised`) is a damper of mu f_n / v_eps; the linearised push "
        f"then has a slow lateral creep mode ({crit('regularised', 'creep')}"
        + (f"; at 20 N growth {creep['re_s_1_s']:.4f} 1/s, period "
           f"{_f(creep['period_s'], 0)} s" if creep and creep.get("period_s") else "")
        + f") and {crit('regularised', 'pitch')} as the tip slides vertically: the tip drifted "
        "sideways and yaw crept during long pushes on the reference engine while the "
        "force-based verdict called the phase stable. With the stick-slip foam, "
        f"{crit('implemented', 'creep').replace('creep', 'the creep mode')}; on MuJoCo, "
        f"{crit('mujoco_implemented', 'creep').replace('creep', 'a slow lateral mode')}.")
    sweep = reg.get("friction_sweep") or []
    sweep = impl.get("friction_sweep") or []
    if sweep:
        cells = [f"mu {r['value']:g}: creep {_crit_cell(r['critical_N'].get('creep'))}, yaw "
                 f"{_crit_cell(r['critical_N'].get('yaw'))}, pitch "
                 f"{_crit_cell(r['critical_N'].get('pitch'))}"
                 + (f", the loop cannot hold the push (explicit step unstable) from "
                    f"{_crit_cell(r['critical_N']['stopped'])}"
                    if r["critical_N"].get("stopped") else "") for r in sweep]
        text2 += (" Regularised friction, critical forces against mu: " + "; ".join(cells)
                  + ".")
    return [*out, text2, *_margin_items(stab)]


def _margin_items(stab: dict[str, Any]) -> list[str]:
    """The nonlinear margins beside the local thresholds (data['stability']['margins'])."""
    rows = stab.get("margins")
    if not rows:
        return []
    parts = []
    for kind, what in (("impulse", "sideways impulse at the tip"),
                       ("step", "sideways force step at the tip (0.3 s)")):
        cells = [f"mu {r['friction']:g}, {r['f_push_N']:.0f} N, plate {r['plate_l_m']:g} m: "
                 f"{r['margin_text']}" for r in rows if r["kind"] == kind]
        if cells:
            parts.append(f"largest {what}: " + "; ".join(cells))
    return [
        "**These thresholds are local.** A linearisation sees infinitesimal disturbances: with "
        "the tip held by friction the stuck tip never slides in the linear model, so \"no "
        "threshold\" holds for any mu > 0 and says nothing about a finite push sideways. The "
        "nonlinear margins (`comshift analyze stability --margin`, batched simulation of the "
        "reference plant: a steady push settles, then one disturbance; survived when, 4 s "
        "later, the run has not failed, the tip touches, the force is within 20 % of its "
        "value before and the body moved less than 5 cm along the wall) see the friction: "
        + "; ".join(parts) + "."]


def _value(cases: dict[str, Any], key: str, mode: str) -> float | None:
    """A case's critical force of a mode [N] (None: not computed or stable on the grid)."""
    return (cases.get(key) or {}).get("critical_N", {}).get(mode)


def _crit_cell(v: float | None) -> str:
    if v is None:
        return "none"
    return f"< {-v:.0f} N" if v < 0 else f"{v:.1f} N"


def _estimate_items(est: dict[str, Any] | None) -> list[str]:
    """The force estimate's item (data['estimate']).

    One shared thrust model and a mixed one, and the fits of the paper's readings.
    """
    if not est:
        return []
    rat = {(r["scenario"], r["phase"]): r for r in est["ratios"]}
    s1 = [r for r in est["ratios"] if r["scenario"] == "scenario1" and r["phase"] != "dp_0.6"]
    g, off, same = est["gain"], est["offset"], est["same_condition"]
    err_g = {(r["scenario"], r["phase"]): r["error_N"] for r in g["rows"]}
    err_o = {(r["scenario"], r["phase"]): r["error_N"] for r in off["rows"]}
    low = ("scenario2", "dp_0.2")
    text = "**The force estimate: one consistent thrust model.** "
    pl = est.get("pipeline")
    if pl:
        sh, mx = pl["shared"], pl["controller_knows_eta"]
        text += (
            "The paper's pipeline estimated the force from rotor thrusts with thrust-stand "
            f"coefficients on all eight rotors. Rerun at dp = {sh['dp_m']:g} m with the plant's "
            f"lower rotors at eta = {pl['eta']:g}: with the controller sharing the stand's model "
            f"(outcome {sh['outcome']}) the estimate reads {sh['f_stand_estimate_N']:.2f} N, "
            f"what the impedance commands, K_x (dp - f / k) plus the residual lean's share of "
            f"the weight ({sh['f_closed_form_N']:.2f} N in closed form; "
            f"K_x dp / (1 + K_x / k) = {sh['f_consistent_N']:.2f} N, K_x dp = "
            f"{sh['K_dp_N']:.2f} N), while the true push drops to {sh['f_true_N']:.2f} N "
            f"({sh['estimate_over_true']:.3f} of it read, 2 / (1 + eta) = "
            f"{sh['stand_bias']:.3f}): a shared model's loss lowers the push, not the "
            "reading, which stays at K_x dp / (1 + K_x / k) whatever eta, within K_x / k ("
            f"{100 * est['K_x_N_m'] / est['foam_k_N_m']:.1f} %) and the lean's share. Only a "
            "mixed model, a "
            "controller that knows eta and an estimate that does not, raises the reading: "
            f"{mx['f_stand_estimate_N']:.2f} N for a true {mx['f_true_N']:.2f} N "
            f"({mx['estimate_over_true']:.3f}). ")
    text += (
        "The paper's readings over K_x dp / (1 + K_x / k): Scenario 1 "
        + ", ".join(f"{r['over_consistent']:.3f} (dp {r['dp_m']:g})"
                    for r in est["ratios"] if r["scenario"] == "scenario1")
        + "; Scenario 2 "
        + ", ".join(f"{r['over_consistent']:.3f} (dp {r['dp_m']:g})"
                    for r in est["ratios"] if r["scenario"] == "scenario2")
        + f". Scenario 1's {len(s1)} readings with the plate at 0.18 m are fitted by one gain "
        f"g = {g['g']:.3f} on the estimate (a mixed model near eta = {g['eta_equivalent']:.2f}; "
        f"RMS {g['rms_fitted_N']:.2f} N) or by a set-point offset of "
        f"{100 * off['dz_m']:.1f} cm (RMS {off['rms_fitted_N']:.2f} N) alike, but neither fits "
        f"the rest: Scenario 1's {rat[('scenario1', 'dp_0.6')]['f_paper_N']:.0f} N at "
        f"dp 0.6 m (plate 0) misses by {err_g[('scenario1', 'dp_0.6')]:+.2f} / "
        f"{err_o[('scenario1', 'dp_0.6')]:+.2f} N, Scenario 2's "
        f"{rat[low]['f_paper_N']:.0f} N at dp 0.2 m ({rat[low]['over_consistent']:.2f} times "
        f"the consistent estimate) by {err_g[low]:+.2f} / {err_o[low]:+.2f} N (RMS over all "
        f"seven readings {g['rms_all_N']:.2f} / {off['rms_all_N']:.2f} N). At one condition, "
        f"dp {same['dp_m']:g} m with the plate at {same['plate_m']:g}, the paper reads "
        f"{same['scenario1_N']:.0f} N in Scenario 1 and {same['scenario2_N']:.0f} N in Scenario "
        "2: no deterministic model of the push gives both. Nothing in the thrust model explains "
        "the offsets; the plate-at-0.18 m excess is consistent with a mixed model or a "
        "set-point offset that the paper does not report; for Scenario 2's 10 N see the "
        "approach transient above.")
    return [text]


def _demand_text(rows: list[dict[str, float]] | None) -> str:
    if not rows:
        return ""
    a, c = rows[0], rows[-1]
    return (
        f"Statics explain the pattern: at dp = 0.8 m ({a['push_N']:.1f} N) a frictionless level "
        f"push needs {a['back_rotor_N']:.2f} N per back rotor and {a['front_rotor_N']:.2f} N per "
        f"front rotor with the plate at 0, but {c['back_rotor_N']:.2f} N and "
        f"{c['front_rotor_N']:.2f} N with the plate at {c['plate_l_m']:.2f} m: moving the CoM "
        "forward frees back-rotor thrust for pushing and loads the front rotors. At the same "
        "depth a per-rotor limit between the two back-rotor demands would make the fixed-CoM "
        "push saturate while the displaced one holds; but the paper's Scenario 1 holds its "
        "28 N deeper (dp 1.2 m), where the displaced push needs more than the fixed one at "
        "dp 0.8 m, so no single limit gives the paper's contrast (the identification above); "
        "with the assumed 12 N rotors neither is near a limit.")


def to_markdown(bl: list[Block]) -> str:
    """Render blocks to Markdown."""
    out = []
    for kind, *rest in bl:
        if kind == "h1":
            out.append(f"# {rest[0]}\n")
        elif kind == "h2":
            out.append(f"## {rest[0]}\n")
        elif kind == "p":
            out.append(f"{rest[0]}\n")
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in rest[0]) + "\n")
        elif kind == "img":
            out.append(f"![{rest[1]}]({rest[0]})\n\n*{rest[1]}*\n")
        elif kind == "table":
            headers, rows = rest
            lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
            lines += ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows]
            out.append("\n".join(lines) + "\n")
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape, then the two Markdown inline forms the report uses: **bold** and `code`."""
    t = html.escape(text)
    parts = t.split("**")
    t = "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
    parts = t.split("`")
    t = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = t.split("*")
    return "".join(f"<i>{p}</i>" if i % 2 else p for i, p in enumerate(parts))


def to_html(bl: list[Block], root: Path) -> str:
    """Render blocks to one self-contained HTML page (figures embedded)."""
    body = []
    for kind, *rest in bl:
        if kind in ("h1", "h2"):
            body.append(f"<{kind}>{_inline(rest[0])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_inline(rest[0])}</p>")
        elif kind == "ul":
            body.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in rest[0]) + "</ul>")
        elif kind == "img":
            png = (root / rest[0]).read_bytes()
            src = "data:image/png;base64," + base64.b64encode(png).decode()
            body.append(f'<figure><img src="{src}" alt="{html.escape(rest[1])}">'
                        f"<figcaption>{_inline(rest[1])}</figcaption></figure>")
        elif kind == "table":
            headers, rows = rest
            th = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
            trs = "".join("<tr>" + "".join(f"<td>{_inline(str(c))}</td>" for c in r) + "</tr>"
                          for r in rows)
            body.append(f"<table><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table>")
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1050px;margin:2em auto;padding:0 1em;"
        "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:.85em}"
        "td,th{border:1px solid #ccc;padding:.25em .5em;text-align:left}th{background:#f3f3f3}"
        "img{max-width:100%}figure{margin:1em 0}figcaption{font-size:.85em;color:#555}"
        "code{background:#f3f3f3;padding:0 .2em}"
    )
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>comshift reproduction report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")
