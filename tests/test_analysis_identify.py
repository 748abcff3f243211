"""``comshift analyze identify`` (issue 24 item 1): closed forms, the
observations' logic on synthetic metrics, and one small end-to-end search."""

import math
import subprocess
import sys

import numpy as np
import pytest

from comshift.analysis import identify as idf
from comshift.errors import ComshiftInputError
from comshift.model.wrench import WrenchMap
from comshift.params import load_params
from comshift.sim.log import LOG

P = load_params()


def test_static_constraints_closed_form_and_no_overlap():
    rows = idf.static_constraints(P)
    r = rows[0]
    assert r["coaxial_efficiency"] == 1.0
    m, g, L = P.mass.total_kg, P.gravity_m_s2, P.geometry.arm_x_m
    d = P.com_ratio * 0.18
    s1 = math.hypot(22.0 * 1.2, 0.5 * m * g * (1 - d / L)) / 4
    s2 = math.hypot(22.0 * 0.8, 0.5 * m * g) / 4
    assert r["s1_needs_T_max_at_least_N"] == pytest.approx(s1, rel=1e-12)
    assert r["s2_saturates_if_T_max_below_N"] == pytest.approx(s2, rel=1e-12)
    assert (s1, s2) == (pytest.approx(7.02, abs=0.01), pytest.approx(5.83, abs=0.01))
    # no rotor limit saturates S2's top and holds S1's, for any efficiency
    assert not any(r["overlap"] for r in rows)
    # a weaker lower rotor raises both demands by the vertical share
    assert rows[2]["s2_saturates_if_T_max_below_N"] > s2


def test_force_map_fit_recovers_an_affine_map():
    x = np.array([13.2, 13.1, 17.6, 22.0, 26.4, 4.4, 13.2, 17.7])
    fit = idf.fit_force_map(x, 1.1 * x - 1.3)
    assert fit["gain"] == pytest.approx(1.1) and fit["offset_N"] == pytest.approx(-1.3)
    assert fit["max_abs_residual_N"] == pytest.approx(0.0, abs=1e-9)
    assert idf.fit_force_map([math.nan, *x[1:]], x)["gain"] is None
    # the paper's own readings against K_x dp: no one map fits S2's 10 N at dp 0.2 m
    kdp = [22.0 * r[2] for r in idf.PAPER_READINGS]
    fit = idf.fit_force_map(kdp, [r[3] for r in idf.PAPER_READINGS])
    worst = int(np.argmax(np.abs(fit["residuals_N"])))
    assert idf.PAPER_READINGS[worst][:2] == ("s2", "dp_0.2")
    assert fit["max_abs_residual_N"] > 1.5


def _rows(n, **cols):
    rows = np.zeros((n, LOG.size))
    for name, v in cols.items():
        rows[:, LOG.slice(name)] = v
    return rows


def test_stand_estimate_is_the_rotors_force_along_x_w():
    k_t = P.rotor.k_t
    om = np.full(8, 600.0)
    a = 0.7
    H = WrenchMap(P).packed()
    back = 4 * k_t * 600.0**2 * math.sin(a)
    est = idf.stand_estimate_x_W(_rows(3, omega=om, tilt=a), H)
    np.testing.assert_allclose(est, back, rtol=1e-12)
    # yawed by 90 deg the body's x is y_W: nothing along x_W
    est = idf.stand_estimate_x_W(_rows(2, omega=om, tilt=a, rpy_WB=(0.0, 0.0, math.pi / 2)), H)
    np.testing.assert_allclose(est, 0.0, atol=1e-9)
    # pitched nose down by theta: F1 cos(theta) + F3 sin(theta)
    th = 0.1
    F3 = 8 * k_t * 600.0**2 - 4 * k_t * 600.0**2 * (1 - math.cos(a))
    est = idf.stand_estimate_x_W(_rows(1, omega=om, tilt=a, rpy_WB=(0.0, th, 0.0)), H)
    assert est[0] == pytest.approx(back * math.cos(th) + F3 * math.sin(th), rel=1e-12)


def _push(f=13.0, std=0.1, sat=0.0, peak=None, contact=1.0, att=0.01, failed=False):
    return {"failed": failed, "f_mean_N": f, "f_std_N": std, "f_peak_N": peak or f + 0.2,
            "f_est_mean_N": f, "contact_fraction": contact, "saturated_fraction": sat,
            "att_err_max_rad": att, "roll_mean_rad": 0.0, "pos_err_final_m": 0.01}


def _metrics(**s2top):
    s1 = {p: _push(f) for p, f in zip(idf.S1_PUSHES, (13.2, 13.2, 17.6, 22, 26.4), strict=True)}
    s2 = {"dp_0.2": _push(4.4), "dp_0.6": _push(13.2, std=0.5), "dp_0.8": _push(17.6, **s2top)}
    ff = {p: _push(0.0) for p in idf.FF_STEPS}
    return {"s1": s1, "s2": s2, "ff": ff}


def test_observations_on_synthetic_metrics():
    c = idf.Criteria()
    passes, fit = idf.judge(_metrics(), c)
    assert passes["s1_stable"] and passes["s2_low_kept"] and passes["free_flight"]
    assert passes["s2_oscillates_more"]  # 0.5 N against 0.1 N
    assert not passes["s2_top_risky"]
    assert not passes["forces"]  # the paper's 10 N at dp 0.2 m
    for kw in ({"sat": 0.3}, {"std": 2.0}, {"peak": 22.0}, {"contact": 0.9}, {"failed": True},
               {"att": math.radians(15)}):
        assert idf.judge(_metrics(**kw), c)[0]["s2_top_risky"], kw
    m = _metrics()
    m["s1"]["dp_1.2"]["saturated_fraction"] = 0.5  # capped: not "stable at 28 N"
    assert not idf.judge(m, c)[0]["s1_stable"]
    m = _metrics()
    m["ff"]["y_step"]["pos_err_final_m"] = 0.08
    assert not idf.judge(m, c)[0]["free_flight"]
    assert fit["sim_N"][-1] == pytest.approx(17.8)  # S2's top: the peak, as the paper's 20 N


def test_grid_and_input_errors():
    assert len(idf.grid_sets(fast=True)) == 16
    assert len(idf.grid_sets()) == math.prod(len(u.grid) for u in idf.UNKNOWNS)
    with pytest.raises(ComshiftInputError, match="unknown 'bogus'"):
        idf.grid_sets(grids={"bogus": (1.0,)})
    with pytest.raises(ComshiftInputError, match="more than"):
        idf.grid_sets(grids={"thrust_max_n": tuple(np.linspace(5, 12, 100)),
                            "com_y_m": tuple(np.linspace(0, 0.02, 100))})
    for bad in (["--thrust-max-n", "abc"], ["--friction", "-1"], ["--force-tol", "0"],
                ["--write", "/nonexistent/x.yaml"], ["--write", "x.txt"]):
        r = subprocess.run([sys.executable, "-m", "comshift", "analyze", "identify", *bad],
                           capture_output=True, text=True, check=False)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, (bad, r.stderr)


def test_one_set_end_to_end_on_the_bundled_assumptions(tmp_path):
    """The bundled 12 N rotors: S1 stable, S2's top not risky (the issue's finding), and the
    calibrated file it writes is a valid parameter file."""
    res = idf.identify(grids={"thrust_max_n": (12.0,), "coaxial_efficiency": (1.0,),
                             "com_y_m": (0.0,), "friction": (0.4,)})
    (s,) = res.sets
    assert s.passes["s1_stable"] and s.passes["s2_low_kept"] and s.passes["free_flight"]
    assert not s.passes["s2_top_risky"]
    f12 = s.metrics["s1"]["dp_1.2"]
    assert f12["f_mean_N"] == pytest.approx(22.0 * 1.2, rel=0.03)  # K_x dp through the foam
    assert f12["f_est_mean_N"] == pytest.approx(f12["f_mean_N"], rel=0.03)  # eta = 1
    assert 0.8 < s.fit["gain"] < 1.0
    assert "s2_top_risky" in res.never() and "forces" in res.never()
    path = tmp_path / "cal.yaml"
    path.write_text(idf.calibrated_yaml(res))
    p = load_params(path)
    assert p.thrust_max_n == pytest.approx(12.0) and p.mass.com_y_m == 0.0


def test_cli_text_names_what_no_set_explains(tmp_path):
    out = tmp_path / "cal.yaml"
    r = subprocess.run([sys.executable, "-m", "comshift", "analyze", "identify", "--quiet",
                        "--thrust-max-n", "6", "--coaxial-efficiency", "1", "--com-y-m", "0",
                        "--friction", "0.4", "--write", str(out)],
                       capture_output=True, text=True, check=True)
    assert "# no set explains: s2_top_risky" in r.stdout
    assert "S1 dp 1.2 m needs T_max >= 7.02 N" in r.stdout  # the statics, eta 1
    assert load_params(out).thrust_max_n == pytest.approx(6.0)
    # 6 N rotors: S1's 28 N push saturates (the statics: 7.02 N needed), S2's top does not
    data = subprocess.run([sys.executable, "-m", "comshift", "analyze", "identify", "--quiet",
                           "--thrust-max-n", "6", "--coaxial-efficiency", "1", "--com-y-m", "0",
                           "--friction", "0.4", "--json"],
                          capture_output=True, text=True, check=True).stdout
    import json

    (s,) = json.loads(data)["sets"]
    assert not s["passes"]["s1_stable"] and not s["passes"]["s2_top_risky"]
    assert s["metrics"]["s1"]["dp_1.2"]["saturated_fraction"] > 0.5
