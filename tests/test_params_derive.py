"""Values that follow what the user gave (comshift.params.derive), scaled gains, params check."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import pytest

from comshift.errors import ComshiftWarning
from comshift.params import field_table, load_params, with_overrides
from comshift.params.gains import scaled_gains
from comshift.params.load import default_params_dict

V5 = ("name: v5\nmass: {total_kg: 5.0, plate_kg: 1.5}\nrotor: {thrust_max_n: 10.0}\n"
      "geometry: {arm_x_m: 0.162, arm_y_m: 0.192, frame_length_m: 0.48}\n"
      "contact: {stiffness_n_m: 12000.0}\n")


@pytest.fixture
def v5(tmp_path):
    f = tmp_path / "v5.yaml"
    f.write_text(V5)
    return f


def test_bundled_defaults_unchanged_bit_for_bit():
    p, d = load_params(), default_params_dict()
    assert p.model_dump(mode="json") == d
    # scaled gains for the paper's own vehicle are the paper's, exactly
    s = load_params(None, {"control.gains": "scaled"})
    for g in ("K_p", "D", "K_R", "K_w", "K_I", "nav_K_p", "nav_K_d", "nav_K_i"):
        assert list(getattr(s.control, g)) == d["control"][g], g
    assert s.model_dump(mode="json") == {**d, "control": {**d["control"], "gains": "scaled"}}


def test_derived_values_follow(v5):
    src: dict[str, str] = {}
    p = load_params(v5, sources=src)
    assert p.foam.shear_stiffness_n_m == 12000.0  # the bundled ratio 3000 / 3000
    assert p.foam.shear_damping_ns_m == pytest.approx(30.0 * math.sqrt(12000 / 3000))
    # 0.375 (m / m_S) L: the paper's CoM shift (0.8775 / 3.12) 0.18 / 0.135 = 0.375 of L
    assert p.plate.operational_max_m == pytest.approx(0.375 * 5.0 / 1.5 * 0.162, rel=1e-12)
    assert src["foam.shear_stiffness_n_m"].startswith("derived")
    assert src["contact.stiffness_n_m"].startswith("given")
    # a value the user gives is kept
    q = load_params(v5, {"foam.shear_stiffness_n_m": 2000.0})
    assert q.foam.shear_stiffness_n_m == 2000.0
    # and a later change of an input moves a following value, not a given one
    assert with_overrides(p, {"contact.stiffness_n_m": 6000.0}).foam.shear_stiffness_n_m == 6000.0
    assert with_overrides(q, {"contact.stiffness_n_m": 6000.0}).foam.shear_stiffness_n_m == 2000.0


def test_plate_range_held_within_the_travel():
    # a short frame: the travel L + L0 - l_S / 2 binds before 0.375 (m / m_S) L
    p = load_params(None, {"mass.plate_kg": 0.3, "geometry.frame_length_m": 0.2})
    assert p.plate.operational_max_m == pytest.approx(0.135 + 0.2 - 0.05, rel=1e-12)


def test_scaled_gains_keep_the_closed_loop_poles(v5):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ComshiftWarning)
        paper = load_params(v5)
    p = load_params(v5, {"control.gains": "scaled"})
    d = default_params_dict()
    m0, m = d["mass"]["total_kg"], p.mass.total_kg
    # position loop: w = sqrt(K / m), zeta = D / (2 sqrt(K m)) as on the paper's vehicle
    for j in range(3):
        K0, D0 = d["control"]["K_p"][j], d["control"]["D"][j]
        K, D = p.control.K_p[j], p.control.D[j]
        assert math.sqrt(K / m) == pytest.approx(math.sqrt(K0 / m0), rel=1e-12)
        assert D / (2 * math.sqrt(K * m)) == pytest.approx(D0 / (2 * math.sqrt(K0 * m0)), rel=1e-12)
    # attitude loop: K_R / I, K_w / I, K_I / I per axis as on the paper's vehicle
    i_new = (p.inertia.ixx_kgm2, p.inertia.iyy0_kgm2, p.inertia.izz0_kgm2)
    i_old = (d["inertia"]["ixx_kgm2"], d["inertia"]["iyy0_kgm2"], d["inertia"]["izz0_kgm2"])
    for g in ("K_R", "K_w", "K_I"):
        for i in range(3):
            assert getattr(p.control, g)[i] / i_new[i] == pytest.approx(
                d["control"][g][i] / i_old[i], rel=1e-12)
    assert p.control.c2 == paper.control.c2
    assert scaled_gains(p, d)["K_p"] == p.control.K_p
    src = {k: s for k, _, _, s in field_table(p, {"control.K_p": "derived: x"})}
    assert src["control.K_p"] == "derived: x"


def test_paper_gains_on_another_vehicle_warn(v5):
    with pytest.warns(ComshiftWarning, match="control.gains: scaled"):
        load_params(v5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ComshiftWarning)
        load_params(v5, {"control.gains": "scaled"})
        load_params(None, {"mass.total_kg": 3.3})  # a 6 % model error: quiet


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "comshift", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def test_params_check_hover_and_push(v5, tmp_path):
    r = _cli("params", "check", str(v5))
    assert r.returncode == 0, r.stderr
    assert "hover: at every plate position" in r.stdout and "push (static envelope" in r.stdout
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text("mass: {total_kg: 5.0, plate_kg: 1.5}\nrotor: {thrust_max_n: 6.0}\n")
    r = _cli("params", "check", str(heavy))
    assert r.returncode == 2
    err = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(err) == 1 and "rotor.thrust_max_n" in err[0] and "cannot hover" in err[0]


def test_params_show_labels(v5):
    r = _cli("params", "show", "--params", str(v5))
    assert r.returncode == 0, r.stderr
    rows = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln and not ln.startswith("#")}
    assert "given" in rows["rotor.thrust_max_n"]
    assert "derived" in rows["rotor.omega_max_rad_s"]
    assert " rad/s " in rows["sensors.gyro.noise"] and " deg " in rows["sensors.tilt_encoder.noise"]
    assert "see sensor" not in r.stdout
