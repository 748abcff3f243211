"""Static analyses: planar wrench analysis, h_f table, push-force envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comshift.analysis.envelope import (
    make_problem,
    planar_envelope,
    push_envelope,
    solve_at_tilt,
    thrust_map,
)
from comshift.analysis.hf import PAPER_ROWS, force_factor, hf_table, read_rows
from comshift.analysis.static_wrench import wrench_analysis
from comshift.errors import ComshiftInputError
from comshift.model.wrench import thrust_wrench_map
from comshift.params import load_params, with_overrides

# ---------------------------------------------------------------- planar wrench analysis


def test_wrench_paper_values():
    res = wrench_analysis()  # G0 = 30 N, T2 = 20 N, l1 + l2 = 0.27 m
    r = res.r_l
    i_half = int(np.flatnonzero(np.isclose(r, 0.5))[0])
    assert res.f_c_n[i_half] == pytest.approx(math.sqrt(175.0), abs=1e-12)  # 13.23 N
    assert res.f_c_n[i_half] == pytest.approx(13.23, abs=5e-3)
    assert r[0] == 0.0 and res.f_c_n[0] == pytest.approx(20.0, abs=1e-12)
    assert res.t1_n[0] == pytest.approx(30.0) and res.f_g_n[0] == 0.0
    beyond = r >= 2.0 / 3.0 - 1e-12
    assert beyond.sum() >= 34 and np.all(res.f_c_n[beyond] == 0.0)
    assert np.all(res.f_c_n[~beyond] > 0.0)


def test_wrench_grid_holds_critical_ratio_exactly():
    res = wrench_analysis(points=101)  # 2/3 is not a point of linspace(0, 1, 101)
    assert len(res.r_l) == 102 and (res.r_l == 20.0 / 30.0).sum() == 1
    assert np.all(np.diff(res.r_l) > 0.0)
    res4 = wrench_analysis(points=4)  # 2/3 is (up to rounding) a grid point: replaced, not added
    assert len(res4.r_l) == 4 and 20.0 / 30.0 in res4.r_l
    assert res.r_l_critical == 20.0 / 30.0


def test_wrench_equilibrium_on_every_row():
    res = wrench_analysis(g0_n=30.0, t2_n=20.0, spacing_m=0.27, points=41)
    # torque about the CoM: front thrust at l1, back vertical component at l2
    np.testing.assert_allclose(res.t1_n * res.l1_m, res.f_g_n * res.l2_m, atol=1e-12)
    np.testing.assert_allclose(res.t1_n + res.f_g_n, 30.0, atol=1e-12)  # vertical forces
    np.testing.assert_allclose(res.l1_m + res.l2_m, 0.27, atol=1e-15)
    ok = res.f_c_n > 0
    np.testing.assert_allclose(res.f_c_n[ok] ** 2 + res.f_g_n[ok] ** 2, 400.0, rtol=1e-12)


def test_wrench_strong_back_rotor_never_reaches_zero():
    res = wrench_analysis(g0_n=30.0, t2_n=35.0, points=11)
    assert res.r_l_critical is None and len(res.r_l) == 11
    assert res.f_c_n[-1] == pytest.approx(math.sqrt(35.0**2 - 30.0**2))


@pytest.mark.parametrize(
    "kwargs", [{"g0_n": 0.0}, {"g0_n": -30.0}, {"t2_n": 0.0}, {"t2_n": -1.0}, {"points": 1},
               {"spacing_m": 0.0}, {"g0_n": math.nan}]
)
def test_wrench_rejects_bad_inputs(kwargs):
    with pytest.raises(ComshiftInputError) as exc:
        wrench_analysis(**kwargs)
    assert "\n" not in str(exc.value)


# ---------------------------------------------------------------- h_f


def test_hf_formula_on_paper_rows():
    expected = {  # f_p / (9.8 m0 n_t) written out
        "s1 (scenario 1)": 28.0 / (9.8 * 3.12 * 1),
        "s1 (scenario 2)": 15.0 / (9.8 * 3.12 * 1),
        "s2": 40.0 / (9.8 * 3.30 * 2),
        "s3": 30.0 / (9.8 * 4.00 * 1),
        "s4": 15.0 / (9.8 * 1.50 * 2),
    }
    assert [r.system for r in PAPER_ROWS] == list(expected)
    for row in PAPER_ROWS:
        assert row.h_f == pytest.approx(expected[row.system], rel=1e-12)
    assert [r.dof for r in PAPER_ROWS] == [5, 5, 5, 6, 4]


def test_hf_against_printed_table():
    for row in PAPER_ROWS:
        assert abs(row.h_f - row.h_f_paper) < 0.01
        if row.system == "s3":
            # Documented discrepancy: 30 / 39.2 = 0.7653 rounds to 0.77; the paper prints 0.76.
            assert row.h_f == pytest.approx(0.7653, abs=1e-4)
            assert round(row.h_f, 2) == 0.77 and row.h_f_paper == 0.76
        else:
            assert round(row.h_f, 2) == row.h_f_paper


def test_hf_reads_csv_and_yaml(tmp_path):
    csv_file = tmp_path / "rows.csv"
    csv_file.write_text("system,mass_kg,dof,n_tilt,f_p_N\nmine,2.0,5,1,19.6\n")
    yaml_file = tmp_path / "rows.yaml"
    yaml_file.write_text("- {system: a, mass_kg: 1.0, dof: 6, n_tilt: 2, f_p_N: 9.8}\n")
    (mine,) = read_rows(csv_file)
    (a,) = read_rows(yaml_file)
    assert mine.h_f == pytest.approx(1.0) and mine.h_f_paper is None
    assert a.h_f == pytest.approx(0.5) and a.n_tilt == 2
    table = hf_table([mine, a])
    assert len(table) == 7 and table[-1] is a
    assert force_factor(9.8, 1.0, 1) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("system,mass_kg,dof,n_tilt\nx,1,5,1\n", "missing column 'f_p_N'"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,0,5,1,10\n", "mass_kg"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,-2,5,1,10\n", "mass_kg"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,2,5,1,0\n", "f_p_N"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,2,5,0,10\n", "n_tilt"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,2,5,1.5,10\n", "n_tilt"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,heavy,5,1,10\n", "mass_kg"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,2,5,1,\n", "missing column 'f_p_N'"),
        ("system,mass_kg,dof,n_tilt,f_p_N\n", "no rows"),
    ],
)
def test_hf_rejects_bad_rows(tmp_path, text, needle):
    f = tmp_path / "rows.csv"
    f.write_text(text)
    with pytest.raises(ComshiftInputError) as exc:
        read_rows(f)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_hf_rejects_bad_files(tmp_path):
    for name, text in (("r.txt", "x"), ("r.yaml", "a: [1"), ("r.yaml", "system: x")):
        f = tmp_path / name
        f.write_text(text)
        with pytest.raises(ComshiftInputError):
            read_rows(f)
    with pytest.raises(ComshiftInputError, match="no such file"):
        read_rows(tmp_path / "missing.csv")
    f = tmp_path / "r.yml"
    f.write_text("rows:\n  - {system: a, mass_kg: 1.0, dof: 6, f_p_N: 9.8}\n")
    with pytest.raises(ComshiftInputError, match="row 1: missing column 'n_tilt'"):
        read_rows(f)


# ---------------------------------------------------------------- envelope

PLATE_L = [0.0, 0.09, 0.18]


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def other_params(params):
    """Not the default: other L, W, L0, masses, drag and plate range."""
    return with_overrides(params, {
        "geometry.arm_x_m": 0.2, "geometry.arm_y_m": 0.12, "geometry.frame_length_m": 0.5,
        "mass.total_kg": 3.6, "mass.plate_kg": 1.2, "plate.operational_max_m": 0.3,
        "rotor.k_b": 3.0e-7,
    })


@pytest.fixture(scope="module")
def envelopes(params):
    return {fr: push_envelope(params, friction=fr, plate_l_m=PLATE_L) for fr in (False, True)}


def planar_formula(params, l, t2):
    """sqrt(T2^2 - (m g r_l)^2), r_l = (L - d) / (2 L), d = m_S l / m (written out)."""
    m, g, L = params.mass.total_kg, params.gravity_m_s2, params.geometry.arm_x_m
    r_l = (L - params.mass.plate_kg / m * l) / (2 * L)
    return math.sqrt(t2**2 - (m * g * r_l) ** 2)


@pytest.mark.parametrize("which", ["default", "other"])
@pytest.mark.parametrize("t2", [20.0, 40.0])
def test_envelope_reduces_to_planar_analysis(params, other_params, which, t2):
    p = params if which == "default" else other_params
    ls = [0.0, 0.5 * p.plate.operational_max_m, p.plate.operational_max_m]
    env = push_envelope(p, plate_l_m=ls, thrust_max_n=None, back_thrust_total_n=t2)
    for pt, l in zip(env.points, ls, strict=True):
        assert pt.f_max_n == pytest.approx(planar_formula(p, l, t2), abs=1e-5)
        assert pt.thrusts_n[[2, 3, 4, 7]].sum() == pytest.approx(t2, abs=1e-6)
        assert np.all(pt.thrusts_n >= -1e-9)
        assert "back_thrust_total" in pt.binding


def test_envelope_grows_with_plate_position(envelopes, params):
    f = envelopes[False].f_max_n
    assert np.all(np.diff(f) > 0.1) and f[-1] > f[0] + 1.0
    # Front rotors never saturate here, so the back group's limit 4 T_max plays T2.
    for pt in envelopes[False].points:
        assert pt.f_max_n == pytest.approx(planar_formula(params, pt.plate_l_m, 48.0), abs=1e-5)
        assert pt.binding == ("back_thrust_max",)
        np.testing.assert_allclose(pt.thrusts_n[[2, 3, 4, 7]], 12.0, atol=1e-7)


def test_envelope_friction_never_hurts(envelopes):
    free, fric = envelopes[False], envelopes[True]
    assert np.all(fric.f_max_n >= free.f_max_n - 1e-9)
    # With friction the wall carries the back rotors' weight share: a = 90 deg, f = sum T_back.
    for pt in fric.points:
        assert pt.f_max_n == pytest.approx(48.0, abs=1e-6)
        assert math.degrees(pt.tilt_rad) == pytest.approx(90.0, abs=1e-9)
        assert "tilt_max" in pt.binding and "back_thrust_max" in pt.binding


def wrench_written_out(params, alpha, T, F_C_B, d):
    """Total wrench about O_B in B from rotor layout, drag, contact and gravity, term by term."""
    L, W = params.geometry.arm_x_m, params.geometry.arm_y_m
    k = params.rotor.k_b / params.rotor.k_t
    pos = {1: (L, -W), 2: (L, W), 3: (-L, W), 4: (-L, -W), 5: (-L, -W), 6: (L, -W), 7: (L, W),
           8: (-L, W)}
    F, G = np.zeros(3), np.zeros(3)
    for i in range(1, 9):
        axis = (np.array([math.sin(alpha), 0.0, math.cos(alpha)]) if i in (3, 4, 5, 8)
                else np.array([0.0, 0.0, 1.0]))
        f_i = T[i - 1] * axis
        F += f_i
        G += np.cross([*pos[i], 0.0], f_i) + (-1) ** i * k * T[i - 1] * axis
    p_BT = np.array([L + params.geometry.frame_length_m, 0.0, 0.0])
    f_grav = np.array([0.0, 0.0, -params.mass.total_kg * params.gravity_m_s2])
    F += F_C_B + f_grav
    G += np.cross(p_BT, F_C_B) + np.cross([d, 0.0, 0.0], f_grav)
    return np.concatenate([F, G])


@pytest.mark.parametrize("friction", [False, True])
def test_envelope_optimum_is_an_equilibrium_within_limits(envelopes, params, friction):
    lo, hi = params.tilt_range_rad
    mu = params.contact.friction
    for pt in envelopes[friction].points:
        d = params.mass.plate_kg / params.mass.total_kg * pt.plate_l_m
        w = wrench_written_out(params, pt.tilt_rad, pt.thrusts_n, pt.contact_force_B_n, d)
        np.testing.assert_allclose(w, 0.0, atol=1e-6)
        assert np.all(pt.thrusts_n >= -1e-9) and np.all(pt.thrusts_n <= 12.0 + 1e-9)
        assert lo - 1e-12 <= pt.tilt_rad <= hi + 1e-12
        f_n, f_t = -pt.contact_force_B_n[0], pt.contact_force_B_n[1:]
        assert f_n == pytest.approx(pt.f_max_n, abs=1e-9) and f_n > 0
        if friction:
            assert np.hypot(*f_t) <= mu * f_n + 1e-9
        else:
            assert np.all(f_t == 0.0)


def test_envelope_tilt_search_is_not_beaten_by_a_fine_grid(params, envelopes):
    pt = envelopes[False].points[1]
    prob = make_problem(params, pt.plate_l_m)
    for a in np.radians(np.linspace(-90.0, 90.0, 73)):
        sol = solve_at_tilt(prob, a)
        if sol.feasible:
            assert sol.f_n <= pt.f_max_n + 1e-9


def test_envelope_lower_rotor_efficiency(params):
    p = with_overrides(params, {"rotor.coaxial_efficiency": 0.8})
    env = push_envelope(p, plate_l_m=[0.0, 0.18])
    t2 = 2 * 12.0 + 2 * 9.6  # back rotors 3, 4 upper; 5, 8 lower
    assert env.back_thrust_max_n == pytest.approx(t2)
    for pt in env.points:
        assert pt.f_max_n == pytest.approx(planar_formula(p, pt.plate_l_m, t2), abs=1e-5)
        np.testing.assert_allclose(pt.thrusts_n[[2, 3, 4, 7]], [12.0, 12.0, 9.6, 9.6], atol=1e-7)
    np.testing.assert_allclose(env.f_max_n, planar_envelope(p, env.plate_l_m, t2), atol=1e-5)


def test_envelope_friction_cone_binds_when_mu_is_small(params):
    p = with_overrides(params, {"contact.friction": 0.1})
    (pt,) = push_envelope(p, friction=True, plate_l_m=[0.0]).points
    f_n, f_tz = -pt.contact_force_B_n[0], pt.contact_force_B_n[2]
    assert "friction_cone" in pt.binding and "tilt_max" not in pt.binding
    assert f_tz == pytest.approx(-0.1 * f_n, abs=1e-6)  # the wall pushes the tip down
    no_fric = planar_formula(params, 0.0, 48.0)
    assert no_fric < pt.f_max_n < 48.0


def test_envelope_reports_infeasible_plate_positions(params):
    p = with_overrides(params, {"mass.total_kg": 12.0})  # weight 118 N > 8 x 12 N
    (pt,) = push_envelope(p, plate_l_m=[0.0]).points
    assert not pt.feasible and math.isnan(pt.f_max_n)
    row = pt.as_json()
    assert row["f_max_N"] is None and row["binding"] == ["infeasible"]


def test_thrust_map_matches_model(params):
    for a in (-0.7, 0.0, 0.4, 1.3):
        A = thrust_wrench_map(a, 0.135, 0.16, params.rotor.k_b / params.rotor.k_t)
        np.testing.assert_allclose(thrust_map(a, params), A, atol=1e-15)
    p = with_overrides(params, {"rotor.coaxial_efficiency": 0.5})
    A_full = thrust_wrench_map(0.3, 0.135, 0.16, params.rotor.k_b / params.rotor.k_t)
    A_eta = thrust_map(0.3, p)
    np.testing.assert_allclose(A_eta[:3], A_full[:3], atol=1e-15)
    drag_part = A_full[3:] - thrust_wrench_map(0.3, 0.135, 0.16, 0.0)[3:]
    np.testing.assert_allclose(A_eta[3:, 4:] - A_full[3:, 4:], drag_part[:, 4:], atol=1e-15)


def test_envelope_rejects_bad_options(params):
    with pytest.raises(ComshiftInputError, match="unbounded"):
        push_envelope(params, thrust_max_n=None, plate_l_m=[0.0])
    with pytest.raises(ComshiftInputError, match="back_thrust_total_n"):
        push_envelope(params, back_thrust_total_n=60.0, plate_l_m=[0.0])
    with pytest.raises(ComshiftInputError, match="points"):
        push_envelope(params, points=1)
