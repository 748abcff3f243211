"""``comshift analyze wrench|hf|envelope|stability``: static analyses, linearised push."""

from __future__ import annotations

import argparse
import math
from typing import Any

from comshift.cli._common import (
    add_params_arg,
    check_png_path,
    format_table,
    params_from_args,
    print_json,
)
from comshift.errors import ComshiftInputError

#: Most grid points of ``analyze wrench`` (closed forms: the table is the cost).
MAX_WRENCH_POINTS = 100_000
#: Most plate positions of ``analyze envelope`` (one optimisation each, about 0.2 s).
MAX_ENVELOPE_POINTS = 1000


def _check_points(option: str, points: int, limit: int, least: int = 2) -> None:
    """Refuse a grid size outside [least, limit] before any work (one line)."""
    if not least <= points <= limit:
        raise ComshiftInputError(f"{option} {points}: must be in {least}..{limit}")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` command group."""
    p = sub.add_parser("analyze",
                       help="analyses: wrench, hf, envelope, stability, identify, lateral, plants")
    psub = p.add_subparsers(dest="analyze_command", metavar="ANALYSIS")
    psub.required = True
    _register_wrench(psub)
    _register_hf(psub)
    _register_envelope(psub)
    _register_stability(psub)
    _register_identify(psub)
    _register_lateral(psub)
    _register_plants(psub)


def _add_output_args(p: argparse.ArgumentParser) -> None:
    """Add ``--json`` and ``--plot FILE.png``."""
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--plot", metavar="FILE.png", help="also save a figure to this PNG file")


def _register_wrench(psub: argparse._SubParsersAction) -> None:
    w = psub.add_parser(
        "wrench", help="planar wrench analysis: f_c, f_g, T1 over r_l",
        description="The paper's planar analysis (G0 = 30 N, T2 = 20 N, l1 + l2 = 0.27 m). With "
        "--params the platform's values are used: G0 = m g, T2 = the back rotors' thrust limit, "
        "l1 + l2 = 2L, and the r_l its plate reaches is printed; --g0/--t2/--spacing still win.")
    add_params_arg(w)
    w.add_argument("--g0", type=float, default=None, metavar="N",
                   help="weight G0 [N] (30; with --params m g)")
    w.add_argument("--t2", type=float, default=None, metavar="N",
                   help="back-rotor thrust T2 [N] (20; with --params the back rotors' limit)")
    w.add_argument("--spacing", type=float, default=None, metavar="M",
                   help="rotor spacing l1 + l2 [m] (0.27; with --params 2L)")
    w.add_argument("--points", type=int, default=101, metavar="N",
                   help="grid points on r_l in [0, 1] (101; r_l = T2/G0 is added)")
    _add_output_args(w)
    w.set_defaults(func=_wrench)


def _register_hf(psub: argparse._SubParsersAction) -> None:
    h = psub.add_parser(
        "hf", help="force factor h_f = f_p / (9.8 m0 n_t) (paper's table)",
        description="The paper's h_f table. With --params a row for that platform is added, "
        "its f_p the largest steady push of its static envelope (comshift analyze envelope), "
        "labelled as such.")
    add_params_arg(h)
    h.add_argument("--rows", metavar="FILE",
                   help="CSV or YAML rows (system, mass_kg, dof, n_tilt, f_p_N) to append")
    _add_output_args(h)
    h.set_defaults(func=_hf)


def _register_envelope(psub: argparse._SubParsersAction) -> None:
    e = psub.add_parser("envelope", help="largest steady push force against plate position")
    add_params_arg(e)
    e.add_argument("--friction", action="store_true",
                   help="allow wall friction |f_t| <= mu f_n (mu = contact.friction)")
    e.add_argument("--points", type=int, default=19, metavar="N",
                   help="plate positions on [0, plate.operational_max_m] (19)")
    _add_output_args(e)
    e.set_defaults(func=_envelope)


def _wrench(args: argparse.Namespace) -> int:
    from comshift.analysis.static_wrench import wrench_analysis

    _check_points("--points", args.points, MAX_WRENCH_POINTS)
    plot = check_png_path(args.plot)
    g0, t2, spacing, reach = 30.0, 20.0, 0.27, None
    if args.params is not None:
        from comshift.analysis.envelope import push_envelope
        from comshift.control.law import plate_limit_m

        params = params_from_args(args)
        L = params.geometry.arm_x_m
        g0, spacing = params.mass.total_kg * params.gravity_m_s2, 2.0 * L
        t2 = push_envelope(params, points=2).back_thrust_max_n or math.inf
        d_max = params.com_ratio * plate_limit_m(params)
        reach = ((L - d_max) / (2 * L), 0.5, params.name)
    g0 = g0 if args.g0 is None else args.g0
    t2 = t2 if args.t2 is None else args.t2
    spacing = spacing if args.spacing is None else args.spacing
    res = wrench_analysis(g0, t2, spacing, args.points)
    if args.json:
        extra = {} if reach is None else {"platform": reach[2], "r_l_reach": list(reach[:2])}
        print_json({"inputs": {**res.inputs(), **extra}, "rows": res.rows()})
    else:
        rc = res.r_l_critical
        crit = f"{rc:.4g}" if rc is not None else "none in [0, 1) (T2 >= G0)"
        print(f"# G0 = {res.g0_n:.4g} N, T2 = {res.t2_n:.4g} N, l1 + l2 = {res.spacing_m:.4g} m; "
              f"f_c = 0 from r_l = T2/G0 = {crit}")
        if reach is not None:
            print(f"# platform {reach[2]}: its plate reaches r_l = {reach[0]:.4g} (plate at its "
                  f"limit) .. {reach[1]:g} (plate at l = 0)")
        table = zip(res.r_l, res.f_g_n, res.t1_n, res.f_c_n, res.l1_m, res.l2_m, strict=True)
        print(format_table(["r_l", "f_g_N", "T1_N", "f_c_N", "l1_m", "l2_m"],
                           [[float(v) for v in row] for row in table]))
    if plot is not None:
        from comshift.analysis.plots import plot_wrench

        plot_wrench(res, plot)
    return 0


def _hf_note(h_f: float, paper: float | None) -> str:
    """Text for the table when the formula, rounded to 2 decimals, differs from the paper."""
    if paper is None or round(h_f, 2) == paper:
        return ""
    return f"formula rounds to {round(h_f, 2):.2f}, paper prints {paper:.2f}"


def _hf(args: argparse.Namespace) -> int:
    from comshift.analysis.hf import hf_table, read_rows

    plot = check_png_path(args.plot)
    extra = list(read_rows(args.rows)) if args.rows else []
    if args.params is not None:
        from comshift.analysis.envelope import push_envelope
        from comshift.analysis.hf import HfRow

        params = params_from_args(args)
        env = push_envelope(params)
        f_p = max((p["f_max_N"] or 0.0) for p in env.rows())
        extra.append(HfRow(f"{params.name} (static envelope)", params.mass.total_kg, 5, 1, f_p))
    rows = hf_table(tuple(extra))
    if args.json:
        print_json({"rows": [r.as_json() for r in rows]})
    else:
        print("# h_f = f_p / (9.8 m0 n_t)")
        body = [
            [r.system, r.mass_kg, r.dof, r.n_tilt, r.f_p_n, f"{r.h_f:.3f}",
             "-" if r.h_f_paper is None else f"{r.h_f_paper:.2f}", _hf_note(r.h_f, r.h_f_paper)]
            for r in rows
        ]
        print(format_table(
            ["system", "mass_kg", "dof", "n_tilt", "f_p_N", "h_f", "h_f_paper", "note"], body))
    if plot is not None:
        from comshift.analysis.plots import plot_hf

        plot_hf(rows, plot)
    return 0


def _envelope_table(rows: list[dict[str, Any]], planar: list[float] | None) -> str:
    """The envelope as a text table (planar column when the rotors are bounded)."""
    def num(v: float | None) -> float:
        return math.nan if v is None else float(v)

    body = []
    for i, r in enumerate(rows):
        line = [r["plate_l_m"], num(r["f_max_N"]), num(r["tilt_deg"]),
                r["thrusts_N"] or "-", ",".join(r["binding"]) or "-"]
        if planar is not None:
            line.insert(2, planar[i])
        body.append(line)
    head = ["plate_l_m", "f_max_N", "tilt_deg", "thrusts_N", "binding"]
    if planar is not None:
        head.insert(2, "planar_N")
    return format_table(head, body)


def _envelope(args: argparse.Namespace) -> int:
    from comshift.analysis.envelope import planar_envelope, push_envelope

    _check_points("--points", args.points, MAX_ENVELOPE_POINTS)
    plot = check_png_path(args.plot)
    params = params_from_args(args)
    env = push_envelope(params, friction=args.friction, points=args.points)
    rows = env.rows()
    t2 = env.back_thrust_max_n
    planar = None if t2 is None else [float(f) for f in planar_envelope(params, env.plate_l_m, t2)]
    friction = f"mu = {params.contact.friction:g}" if args.friction else "off"
    if args.json:
        print_json({
            "inputs": {"platform": params.name, "friction": args.friction,
                       "mu": params.contact.friction if args.friction else None,
                       "thrust_max_N": params.thrust_max_n, "back_thrust_max_N": t2},
            "planar_reference": {"t2_N": t2, "f_N": planar},
            "rows": rows,
        })
    else:
        print(f"# platform {params.name}: friction {friction}; rotor limit "
              f"{params.thrust_max_n:.4g} N (lower x {params.rotor.coaxial_efficiency:g}); "
              f"planar_N = paper formula with T2 = {t2:.4g} N")
        print(_envelope_table(rows, planar))
    if plot is not None:
        from comshift.analysis.plots import plot_envelope

        plot_envelope(env, params, plot)
    return 0


def _register_stability(psub: argparse._SubParsersAction) -> None:
    s = psub.add_parser(
        "stability", help="closed loop linearised about a steady push: modes, critical forces")
    add_params_arg(s)
    s.add_argument("--projection", choices=("desired", "measured"), default="desired",
                   help="angles of the desired-roll force projection (desired: as implemented)")
    s.add_argument("--engine", choices=("reference", "mujoco"), default="reference",
                   help="plant: reference (regularised friction) or mujoco (soft contact)")
    s.add_argument("--sensors", choices=("realistic", "ideal"), default="realistic",
                   help="sensor suite (realistic: sampling, latency, filter; no noise)")
    s.add_argument("--friction", type=float, metavar="MU",
                   help="wall friction coefficient (default contact.friction)")
    s.add_argument("--plate", type=float, default=0.0, metavar="M",
                   help="plate position held during the push [m] (0)")
    s.add_argument("--latency", type=float, default=0.0, metavar="S",
                   help="latency added to every sensor channel [s] (0)")
    s.add_argument("--v-eps", type=float, default=0.05, metavar="M_S",
                   help="reference plant's friction regularisation speed [m/s] (0.05)")
    s.add_argument("--forces", default="1:40:40", metavar="LO:HI:N",
                   help="push-force grid [N], N points from LO to HI (1:40:40)")
    s.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="critical forces against friction, plate, latency, v_eps or any scalar "
                        "parameter params.<key> (repeatable)")
    s.add_argument("--csv", metavar="FILE.csv", help="also write the long-form table as CSV")
    s.add_argument("--margin", action="store_true",
                   help="also the nonlinear margins: the largest sideways impulse and force "
                        "step at the tip a steady push survives, by batched simulation "
                        "(reference plant), against friction and push depth at --plate")
    s.add_argument("--margin-friction", default="0.05,0.2,0.4,1.0", metavar="MU1,MU2",
                   help="frictions of --margin (0.05,0.2,0.4,1.0)")
    s.add_argument("--margin-dp", default="0.6,1.2", metavar="M1,M2",
                   help="push depths of --margin [m] (0.6,1.2: 13 and 26 N)")
    _add_output_args(s)
    s.set_defaults(func=_stability)


def _force_grid(text: str) -> tuple[float, ...]:
    """``LO:HI:N`` -> N increasing forces from LO to HI [N]."""
    import numpy as np

    from comshift.errors import ComshiftInputError

    try:
        lo_s, hi_s, n_s = text.split(":")
        lo, hi, n = float(lo_s), float(hi_s), int(n_s)
    except ValueError:
        raise ComshiftInputError(f"--forces {text}: must be LO:HI:N, e.g. 1:40:40") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi and 2 <= n <= 400):
        raise ComshiftInputError(f"--forces {text}: must have 0 < LO < HI and 2 <= N <= 400")
    return tuple(float(f) for f in np.linspace(lo, hi, n))


def _sweeps(items: list[str]) -> dict[str, tuple[float, ...]]:
    """``NAME=V1,V2`` items -> {name: values}."""
    from comshift.analysis.stability import PARAM_SWEEP, SWEEPS
    from comshift.errors import ComshiftInputError

    out: dict[str, tuple[float, ...]] = {}
    for item in items:
        name, _, vals = item.partition("=")
        if name not in SWEEPS and not name.startswith(PARAM_SWEEP):
            raise ComshiftInputError(f"--sweep {item}: NAME must be one of {', '.join(SWEEPS)} "
                                     f"or {PARAM_SWEEP}<key>")
        try:
            values = tuple(float(v) for v in vals.split(","))
        except ValueError:
            raise ComshiftInputError(f"--sweep {item}: values must be numbers, "
                                     "comma-separated") from None
        if not all(math.isfinite(v) for v in values):
            raise ComshiftInputError(f"--sweep {item}: values must be finite")
        out[name] = values
    return out


def _stability(args: argparse.Namespace) -> int:
    import csv

    from comshift.analysis.stability import STOPPED, StabilityCase, analyse, plot_stability
    from comshift.errors import ComshiftInputError

    plot = check_png_path(args.plot)
    if args.csv is not None and not args.csv.endswith(".csv"):
        raise ComshiftInputError(f"--csv {args.csv}: the file name must end in .csv")
    params = params_from_args(args)
    case = StabilityCase(friction=args.friction, plate_l_m=args.plate, latency_s=args.latency,
                         projection=args.projection, sensors=args.sensors,
                         v_eps_m_s=args.v_eps, engine=args.engine)
    if not (math.isfinite(args.v_eps) and args.v_eps > 0):
        raise ComshiftInputError(f"--v-eps {args.v_eps}: must be > 0")
    mu_m = _floats("--margin-friction", args.margin_friction, 0.0, 10.0)
    dp_m = _floats("--margin-dp", args.margin_dp, 0.0, 10.0)
    res = analyse(params, case, _force_grid(args.forces), _sweeps(args.sweep))
    data = res.as_json()
    if args.margin:
        import sys

        from comshift.analysis.robustness import margins

        rows = margins(frictions=mu_m, dps_m=dp_m, plates_m=(args.plate,),
                       params_file=args.params,
                       say=lambda t: print(t, file=sys.stderr, flush=True))
        data["nonlinear_margins"] = [r.as_json() for r in rows]
    if args.json:
        print_json(data)
    else:
        inp = data["inputs"]
        print(f"# platform {inp['platform']}: {inp['engine']} plant, mu {inp['friction']:g}, "
              f"plate {inp['plate_l_m']:g} m, {inp['projection']} angles in the force "
              f"projection, {inp['sensors']} sensors (+{inp['latency_added_s']:g} s)")
        cf = data["closed_forms_N"]
        print(f"# frictionless closed forms (force fixed in W): yaw (K_R+K_I)/x_T = "
              f"{cf['yaw_static_N']:.3g} N (Routh {cf['yaw_routh_N']:.3g}), pitch "
              f"{cf['pitch_static_N']:.3g} N (Routh {cf['pitch_routh_N']:.3g})")

        def crit(m: str, v: float | None, first: list[str], f0: float) -> str:
            if m in first:
                return f"unstable from the first force ({f0:g} N)"
            if v is None:
                return "none on the grid (locally stable)" if m != STOPPED else "none"
            return f"{v:.2f}"

        print(format_table(["mode", "critical_N"],
                           [[m, crit(m, v, data["unstable_from_first_force"],
                                     data["first_force_N"])]
                            for m, v in data["critical_N"].items()]))
        for sw in data["sweeps"]:
            first, f0 = sw["unstable_from_first_force"], sw["first_force_N"]
            body = ", ".join(f"{m} {crit(m, v, first, f0)}" for m, v in sw["critical_N"].items()
                             if v is not None or m == STOPPED or m in first)
            print(f"# {sw['parameter']} = {sw['value']:g}: {body}")
        print("# these thresholds are local (infinitesimal disturbances); --margin simulates "
              "finite sideways impulses and force steps")
    if args.margin and not args.json:
        print("# nonlinear margins (batched simulation, reference plant): largest sideways "
              "impulse / force step (0.3 s) at the tip the push survives")
        print(format_table(["kind", "dp_m", "plate_m", "mu", "f_push_N", "margin"],
                           [[r["kind"], r["dp_m"], r["plate_l_m"], r["friction"],
                             r["f_push_N"], r["margin_text"]]
                            for r in data["nonlinear_margins"]]))
    if args.csv is not None:
        from comshift.sim.summary import atomic_write

        rows = res.csv_rows()

        def write_csv(tmp: str) -> None:
            with open(tmp, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)

        atomic_write(args.csv, write_csv)
    if plot is not None:
        plot_stability(res, str(plot))
    return 0


def _floats(option: str, text: str, lo: float, hi: float) -> tuple[float, ...]:
    """``V1,V2,...`` -> finite values in [lo, hi] (one line, exit 2, otherwise)."""
    from comshift.errors import ComshiftInputError

    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ComshiftInputError(f"{option} {text}: must be numbers, comma-separated") from None
    if not vals or len(vals) > 100 or not all(math.isfinite(v) and lo <= v <= hi for v in vals):
        raise ComshiftInputError(f"{option} {text}: 1..100 values, each in [{lo:g}, {hi:g}]")
    return vals


def _register_identify(psub: argparse._SubParsersAction) -> None:
    from comshift.analysis.unknowns import UNKNOWNS

    i = psub.add_parser(
        "identify", help="the paper's unknowns from its experiments (batched simulation)",
        description="Search the unknowns the paper leaves open (per-rotor thrust limit, lower "
        "coaxial rotors' efficiency, lateral CoM offset, tip friction; the force estimate's "
        "affine map fitted per set) for the sets consistent with every observation it reports "
        "(Scenario 1 stable to 28 N with the plate at 0.18 m; Scenario 2 risky at dp 0.8 m "
        "with the plate at 0; the eight force readings; free flight), running the experiments "
        "on every set with the fleet kernels. Writes the calibrated platform with --write.")
    add_params_arg(i)
    i.add_argument("--fast", action="store_true",
                   help="coarse grids (16 sets, about 1 min on 2 cores once compiled)")
    i.add_argument("--engine", choices=("reference", "mujoco"), default="reference",
                   help="plant (reference: the parallel fleet kernels; mujoco: mujoco.batch)")
    for u in UNKNOWNS:
        i.add_argument(f"--{u.name.replace('_', '-')}", metavar="V1,V2",
                       help=f"grid of {u.text} [{u.unit}] "
                            f"({','.join(f'{v:g}' for v in u.grid)})")
    i.add_argument("--force-tol", type=float, default=1.5, metavar="N",
                   help="largest residual of the force-estimate map [N] (1.5)")
    i.add_argument("--free-flight-tol", type=float, default=0.05, metavar="M",
                   help="largest final error of a free-flight position step [m] (0.05)")
    i.add_argument("--write", metavar="FILE.yaml", help="write the calibrated platform file")
    i.add_argument("--force", action="store_true", help="overwrite --write's file")
    i.add_argument("--chunk", type=int, default=12, metavar="N",
                   help="vehicles per fleet (memory ~ 10 MB each; 12)")
    i.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    _add_output_args(i)
    i.set_defaults(func=_identify)


def _identify(args: argparse.Namespace) -> int:
    import sys

    from comshift.analysis.identify import (
        OBSERVATION_TEXT,
        OBSERVATIONS,
        UNKNOWNS,
        Criteria,
        calibrated_yaml,
        identify,
    )
    from comshift.errors import ComshiftInputError

    plot = check_png_path(args.plot)
    out = None
    if args.write is not None:
        from comshift.cli._common import check_out_file

        out = check_out_file(args.write, "--write", suffix=".yaml", force=args.force)
    bounds = {"thrust_max_n": (0.01, 1000.0), "coaxial_efficiency": (1e-3, 1.0),
              "com_y_m": (-0.5, 0.5), "friction": (0.0, 10.0)}
    grids = {}
    for u in UNKNOWNS:
        text = getattr(args, u.name)
        if text is not None:
            grids[u.name] = _floats(f"--{u.name.replace('_', '-')}", text, *bounds[u.name])
    for opt, v, hi in (("--force-tol", args.force_tol, 100.0),
                       ("--free-flight-tol", args.free_flight_tol, 10.0)):
        if not (math.isfinite(v) and 0 < v <= hi):
            raise ComshiftInputError(f"{opt} {v}: must be in (0, {hi:g}]")
    _check_points("--chunk", args.chunk, 100, least=1)
    if args.params is not None:
        params_from_args(args)  # a bad file is one line before any run
    crit = Criteria(force_tol_n=args.force_tol, free_flight_tol_m=args.free_flight_tol)

    def say(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    res = identify(fast=args.fast, engine=args.engine, params_file=args.params, grids=grids,
                   criteria=crit, chunk=args.chunk, say=say)
    data = res.as_json()
    if out is not None:
        from comshift.sim.summary import atomic_write_text

        atomic_write_text(out, calibrated_yaml(res))
        data["written"] = str(out)
    if args.json:
        print_json(data)
    else:
        _identify_text(data, OBSERVATIONS, OBSERVATION_TEXT)
    if plot is not None:
        from comshift.analysis.identify import plot_identify

        plot_identify(res, str(plot))
    return 0


def _identify_text(data: dict[str, Any], observations: tuple[str, ...],
                   texts: dict[str, str]) -> None:
    """The identification as text: per observation what it allows, the choice, the gaps."""
    print(f"# {data['n_sets']} parameter sets on the {data['engine']} plant"
          f"{' (fast grid)' if data['fast'] else ''}, {data['wall_time_s']:.0f} s; consistent "
          f"with every observation: {data['n_consistent']}")
    names = [u["name"] for u in data["unknowns"]]
    rows = []
    for ob in data["per_observation"]:
        cells = []
        for n in names:
            r = ob["unknowns"][n]
            v = r["values"]
            cells.append("none" if not v else
                         (f"{min(v):g}..{max(v):g}" if r["constrains"] else "any"))
        rows.append([ob["observation"], ob["passing_sets"], *cells])
    print(format_table(["observation", "sets", *names], rows))
    ch = data["chosen"]
    print(f"# chosen: {', '.join(f'{k} {v:g}' for k, v in ch['values'].items())}; passes "
          f"{sum(ch['passes'].values())}/{len(observations)}")
    fit = ch["fit"]
    if fit.get("gain") is not None:
        print(f"# force map f_paper = {fit['gain']:.3f} f_est {fit['offset_N']:+.2f} N, "
              f"residuals {', '.join(f'{r:+.1f}' for r in fit['residuals_N'])} N")
    for ob in data["never_passed"]:
        print(f"# no set explains: {ob}: {texts[ob]}")
    for ob in data["unexplained_by_best"]:
        if ob not in data["never_passed"]:
            print(f"# not with the others: {ob}: {texts[ob]}")
    for r in data["static_constraints"]:
        print(f"# statics, eta {r['coaxial_efficiency']:g}: S1 dp 1.2 m needs T_max >= "
              f"{r['s1_needs_T_max_at_least_N']:.2f} N; S2 dp 0.8 m saturates only below "
              f"{r['s2_saturates_if_T_max_below_N']:.2f} N: "
              f"{'overlap' if r['overlap'] else 'no T_max does both'}")


def _register_lateral(psub: argparse._SubParsersAction) -> None:
    la = psub.add_parser(
        "lateral", help="a lateral CoM offset with K_I,x = 0: roll error, sideways force",
        description="Steady pushes and a free hover with the plant's CoM y_c to the side and "
        "the controller unaware (the paper's K_I,x = 0): steady roll error, lateral position "
        "error, the tip's sideways force and the share of the friction cone it uses, beside "
        "the closed forms; each push twice: approached in free flight (push) and with the set "
        "point then moved onto the stuck tip (pinned).")
    add_params_arg(la)
    la.add_argument("--offsets", default="0,0.005,0.01,0.02", metavar="M1,M2",
                    help="plant lateral CoM offsets y_c [m] (0,0.005,0.01,0.02)")
    la.add_argument("--dp", default="0.2,0.6,1.2", metavar="M1,M2",
                    help="push depths [m] (0.2,0.6,1.2)")
    la.add_argument("--plates", default="0,0.18", metavar="M1,M2",
                    help="plate positions [m] (0,0.18)")
    la.add_argument("--friction", default="0.4", metavar="MU1,MU2",
                    help="tip-wall friction coefficients (0.4)")
    la.add_argument("--engine", choices=("reference", "mujoco"), default="reference",
                    help="plant")
    _add_output_args(la)
    la.set_defaults(func=_lateral)


def _lateral(args: argparse.Namespace) -> int:
    import sys

    from comshift.analysis.lateral import lateral_effect

    if args.plot is not None:
        from comshift.errors import ComshiftInputError

        raise ComshiftInputError("--plot: analyze lateral has no figure; use --json")
    params = params_from_args(args)
    W = params.geometry.arm_y_m
    offsets = _floats("--offsets", args.offsets, -W * 0.999, W * 0.999)
    rows = lateral_effect(offsets_m=offsets, dps_m=_floats("--dp", args.dp, 0.0, 10.0),
                          plates_m=_floats("--plates", args.plates, 0.0,
                                           params.plate.operational_max_m),
                          frictions=_floats("--friction", args.friction, 0.0, 10.0),
                          engine=args.engine, params_file=args.params,
                          say=lambda s: print(s, file=sys.stderr, flush=True))
    if args.json:
        print_json({"platform": params.name, "engine": args.engine,
                    "rows": [r.as_json() for r in rows]})
        return 0
    print(f"# platform {params.name}, {args.engine} plant; controller unaware of y_c, K_I,x = "
          f"{params.control.K_I[0]:g}; closed forms: e_R,x = -m g y_c / K_R,x, free hover "
          "e_y = (m g)^2 y_c / (K_R,x K_y)")
    print(format_table(
        ["case", "y_c_m", "dp_m", "plate_m", "mu", "outcome", "e_R_x_deg", "cf_deg",
         "roll_deg", "bal_roll_deg", "yaw_deg", "e_y_m", "cf_e_y_m", "f_n_N", "f_y_N",
         "bal_f_y_N", "rigid_f_y_N", "f_z_N", "cone_use", "slip_m"],
        [[r.case, r.com_y_m, "hover" if r.dp_m is None else r.dp_m, r.plate_l_m, r.friction,
          r.outcome, r.e_R_x_deg, r.e_R_x_closed_form_deg, r.roll_deg, r.roll_balance_deg,
          r.yaw_deg, r.e_y_m, r.e_y_closed_form_m, r.f_n_N, r.f_y_N, r.f_y_balance_N,
          r.f_y_rigid_N, r.f_z_N,
          r.friction_demand, r.slip_m] for r in rows]))
    return 0


def _register_plants(psub: argparse._SubParsersAction) -> None:
    from comshift.sweep import plants as pl

    pp = psub.add_parser(
        "plants", help="the reference plant against MuJoCo over a grid of steady pushes",
        description="The same steady push on both plants (batched: the fleet kernels and "
        "mujoco.batch) over a grid of push depths, plate positions, tip friction, pitch "
        "references and per-rotor thrust limits: per engine the steady push force, the sweeps' "
        "verdict and the tip's slip along the wall, the level frictionless static push "
        "K_x dp / (1 + K_x / k) beside them, the differences, and the largest disagreements.")
    add_params_arg(pp)

    def axis(opt: str, default: tuple[float, ...], what: str) -> None:
        pp.add_argument(opt, default=",".join(f"{v:g}" for v in default), metavar="V1,V2",
                        help=f"{what} ({','.join(f'{v:g}' for v in default)})")

    axis("--dp", pl.DPS_M, "push depths at the tip [m]")
    axis("--plates", pl.PLATES_M, "plate positions [m]")
    axis("--friction", pl.FRICTIONS, "tip-wall friction coefficients")
    axis("--pitch", pl.PITCHES_DEG, "pitch references of the push [deg] (+: nose down)")
    pp.add_argument("--thrust-max", metavar="N1,N2",
                    help="per-rotor thrust limits [N] (the platform's)")
    pp.add_argument("--hold", type=float, default=12.0, metavar="S",
                    help="the push's hold [s]; its second half is averaged (12)")
    pp.add_argument("--engine", choices=(*pl.ENGINES, "both"), default="both",
                    help="plants to run (both)")
    pp.add_argument("--chunk", type=int, default=24, metavar="N",
                    help="vehicles per fleet (memory ~ 10 MB each; 24)")
    pp.add_argument("--mujoco-cone", choices=("pyramidal", "elliptic"), default="pyramidal",
                    help="MuJoCo's friction cone (pyramidal: MuJoCo's default)")
    pp.add_argument("--mujoco-impratio", type=float, default=1.0, metavar="R",
                    help="MuJoCo's impratio, frictional / normal constraint impedance (1: "
                         "MuJoCo's default; 50 makes its friction hold)")
    pp.add_argument("--json", nargs="?", const="-", metavar="FILE.json",
                    help="JSON: printed (no FILE) or written to FILE.json")
    pp.add_argument("--csv", metavar="FILE.csv", help="also write the table as CSV")
    pp.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    pp.set_defaults(func=_plants)


def _plants(args: argparse.Namespace) -> int:
    import sys

    from comshift.cli._common import check_out_file
    from comshift.sweep import plants as pl

    params = params_from_args(args)
    csv_out = None if args.csv is None else check_out_file(args.csv, "--csv", suffix=".csv")
    json_out = None if args.json in (None, "-") else check_out_file(args.json, "--json",
                                                                   suffix=".json")
    if not (math.isfinite(args.hold) and 4.0 <= args.hold <= 600.0):
        raise ComshiftInputError(f"--hold {args.hold}: must be in [4, 600] s")
    _check_points("--chunk", args.chunk, 200, least=1)
    if not (math.isfinite(args.mujoco_impratio) and 1.0 <= args.mujoco_impratio <= 1e4):
        raise ComshiftInputError(f"--mujoco-impratio {args.mujoco_impratio}: must be in "
                                 "[1, 10000]")
    mj_friction = (args.mujoco_cone, args.mujoco_impratio)
    thrusts: tuple[float | None, ...] = (None,) if args.thrust_max is None else \
        _floats("--thrust-max", args.thrust_max, 0.01, 1000.0)
    pushes = pl.grid(_floats("--dp", args.dp, -0.5, 5.0),
                     _floats("--plates", args.plates, 0.0, params.plate.operational_max_m),
                     _floats("--friction", args.friction, 0.0, 10.0),
                     _floats("--pitch", args.pitch, -60.0, 60.0), thrusts)
    if len(pushes) > pl.MAX_PUSHES:
        raise ComshiftInputError(f"analyze plants: {len(pushes)} pushes, more than "
                                 f"{pl.MAX_PUSHES}")
    engines = pl.ENGINES if args.engine == "both" else (args.engine,)

    def say(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    rows, wall = pl.compare(pushes, engines=engines, hold_s=args.hold,
                            params_file=args.params, chunk=args.chunk,
                            mujoco_friction=mj_friction, say=say)
    flat = [r.flat() for r in rows]
    data = pl.as_json(rows, wall, platform=params.name, engines=engines, hold_s=args.hold,
                      mujoco_friction=mj_friction)
    if csv_out is not None:
        pl.write_csv(csv_out, flat)
    if json_out is not None:
        from comshift.sim.summary import atomic_write_text

        atomic_write_text(json_out, pl.json_text(data))
    if args.json == "-":
        print_json(data)
        return 0
    mj = (f" (MuJoCo friction: {mj_friction[0]} cone, impratio {mj_friction[1]:g})"
          if "mujoco" in engines else "")
    print(f"# platform {params.name}: {len(pushes)} pushes on {', '.join(engines)}{mj}, "
          f"{wall:.0f} s; f_static = K_x dp / (1 + K_x / k) (level, frictionless)")
    cols = [c for c in pl.TEXT_COLUMNS if c in flat[0]]
    print(format_table(cols, [[r[c] for c in cols] for r in flat]))
    if len(engines) == 2:
        print("# largest disagreements (verdicts first, then |df_N|):")
        for r in pl.largest_disagreements(rows):
            print(f"#   {pl.describe(r)}")
    return 0
