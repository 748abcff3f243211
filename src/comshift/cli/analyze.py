"""``comshift analyze wrench|hf|envelope``: the paper's static analyses."""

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


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` command group."""
    p = sub.add_parser("analyze", help="static analyses: wrench, hf, envelope")
    psub = p.add_subparsers(dest="analyze_command", metavar="ANALYSIS")
    psub.required = True
    _register_wrench(psub)
    _register_hf(psub)
    _register_envelope(psub)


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
