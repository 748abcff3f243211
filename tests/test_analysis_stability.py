"""Tests of comshift.analysis.stability: the linearised push against hand-derived closed forms
(for gains other than the paper's) and against simulated runs bracketing each threshold."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from comshift.analysis import stability as st
from comshift.errors import ComshiftInputError
from comshift.params import load_params, with_overrides

PARAMS = load_params()
X_T = PARAMS.tip_x_m
#: Gains with yaw the first mode to buckle (frictionless, measured angles).
YAW_FIRST = {"control.K_R": [5.0, 6.0, 4.0], "control.K_I": [0.0, 2.0, 1.0],
             "control.K_w": [1.0, 1.6, 0.5]}
#: Gains with pitch first.
PITCH_FIRST = {"control.K_R": [5.0, 4.0, 8.0], "control.K_I": [0.0, 1.5, 0.5],
               "control.K_w": [1.0, 1.2, 0.6]}
FORCES = tuple(float(f) for f in range(2, 24, 2))


def hand_thresholds(over: dict, axis: int, inertia_kgm2: float) -> tuple[float, float]:
    """(static, Routh) frictionless thresholds of one axis, written out by hand [N].

    Rigid body about the tip's lever x_T, world-fixed normal force f, attitude law
    K_R e + K_w e' + K_I (e + c2 int e):  I s^3 + K_w s^2 + (K_R + K_I - f x_T) s + K_I c2 = 0.
    Static: K_R + K_I = f x_T. Routh: K_w (K_R + K_I - f x_T) = I K_I c2.
    """
    K_R, K_I, K_w = (over[f"control.{k}"][axis] for k in ("K_R", "K_I", "K_w"))
    c2 = PARAMS.control.c2
    static = (K_R + K_I) / X_T
    return static, (K_R + K_I - inertia_kgm2 * K_I * c2 / K_w) / X_T


@pytest.mark.parametrize("over, mode, axis, inertia", [
    (YAW_FIRST, "yaw", 2, PARAMS.inertia.izz0_kgm2),
    (PITCH_FIRST, "pitch", 1, PARAMS.inertia.iyy0_kgm2),
])
def test_frictionless_measured_angles_buckle_at_the_closed_form(over, mode, axis, inertia):
    """Ideal sensors (motor and servo lags only): within 2 % below Routh's threshold; with the
    realistic sensors' delays a little lower still, and above the lag-free bound minus 8 %."""
    params = with_overrides(PARAMS, over)
    static, routh = hand_thresholds(over, axis, inertia)
    ideal = st.critical_forces(params, st.StabilityCase(friction=0.0, projection="measured",
                                                        sensors="ideal"), FORCES)
    assert routh * 0.98 < ideal[mode] < routh * 1.002, (ideal, routh)
    real = st.critical_forces(params, st.StabilityCase(friction=0.0, projection="measured"),
                              FORCES)
    assert routh * 0.92 < real[mode] <= ideal[mode] + st.FORCE_TOL_N, (real, routh)
    # the other axis's threshold is higher for these gains: this one is the first to buckle
    other = "pitch" if mode == "yaw" else "yaw"
    assert real[other] is None or real[other] > real[mode]
    assert static > routh


@pytest.mark.parametrize("over, mode", [(YAW_FIRST, "yaw"), (PITCH_FIRST, "pitch")])
def test_thresholds_bracketed_by_simulated_runs(over, mode):
    """The nonlinear closed loop kicked by 0.01 rad: the kick decays at 0.9 f_c and grows (or
    the run diverges) at 1.1 f_c."""
    params = with_overrides(PARAMS, over)
    case = st.StabilityCase(friction=0.0, projection="measured")
    fc = st.critical_forces(params, case, FORCES)[mode]
    assert fc is not None and fc > 0
    below = st.simulate_push(params, st.StabilityCase(push_N=0.9 * fc, friction=0.0,
                                                      projection="measured"), mode, 0.01, 12.0)
    above = st.simulate_push(params, st.StabilityCase(push_N=1.1 * fc, friction=0.0,
                                                      projection="measured"), mode, 0.01, 12.0)
    assert not below.stopped and below.amplification() < 0.5
    assert above.stopped or above.amplification() > 2.0


def test_linearisation_matches_the_simulated_growth_rate():
    """Well above the yaw threshold (a real unstable root) a tiny simulated kick grows at the
    predicted rate (within 5 %)."""
    params = with_overrides(PARAMS, YAW_FIRST)
    case = st.StabilityCase(push_N=13.0, friction=0.0, projection="measured")
    rate = st.linearise(params, case).growth("yaw")
    sim = st.simulate_push(params, case, "yaw", 1e-7, 3.0)
    k = sim.t > 1.0  # after the faster modes have decayed
    fit = np.polyfit(sim.t[k], np.log(np.abs(sim.deviation[k])), 1)[0]
    assert rate > 1.0 and abs(fit - rate) < 0.05 * rate, (fit, rate)


def test_equilibrium_is_the_static_push():
    """The fixed point pushes with K_x (dp - f/k) = f, level, no friction force (v_t = 0)."""
    lin = st.linearise(PARAMS, st.StabilityCase(push_N=12.0))
    assert abs(lin.f_n_N - 12.0) < 1e-6 and lin.residual < 1e-9
    # the sensor schedule of 250 Hz control and 120 Hz mocap repeats every 0.1 s
    assert lin.period_s == pytest.approx(0.1)


REGULARISED = {"foam.friction_model": "regularised"}


def test_regularised_friction_creeps():
    """The former regularised friction (desired angles, mu 0.4, v_eps 0.05 m/s): a slow lateral
    oscillation (period near a minute) that becomes unstable near 9 N (the damper never holds
    the tip), while yaw itself has no threshold up to 22 N."""
    base = st.StabilityCase(overrides=REGULARISED)
    crit = st.critical_forces(PARAMS, base, FORCES)
    assert crit["yaw"] is None and 7.0 < crit["creep"] < 11.0
    lin = st.linearise(PARAMS, st.StabilityCase(push_N=12.0, overrides=REGULARISED))
    creep = [s for s, lb in zip(lin.s, lin.labels, strict=True) if lb == "creep"]
    period = 2 * math.pi / abs(max(creep, key=lambda s: s.real).imag)
    assert 30.0 < period < 120.0


def test_stick_slip_pins_the_tip_closed_forms():
    """The default stick-slip foam holds the tip: the body turns about it and the lateral
    impedance adds K_y x_T^2. Measured angles: yaw buckles near (K_R,z + K_I,z + K_y x_T^2) / x_T
    (other gains than the paper's; within 3 % below); desired angles: no threshold at all."""
    over = {"control.K_R": [5.0, 5.0, 2.0], "control.K_I": [0.0, 3.25, 1.0],
            "control.K_p": [22.0, 30.0, 80.0]}
    params = with_overrides(PARAMS, over)
    pred = (2.0 + 1.0 + 30.0 * X_T**2) / X_T
    grid = tuple(round(pred * f, 3) for f in (0.6, 0.9, 1.1, 1.4))
    meas = st.critical_forces(params, st.StabilityCase(projection="measured"), grid)
    assert pred * 0.97 < meas["yaw"] < pred * 1.005, (meas, pred)
    desired = st.critical_forces(params, st.StabilityCase(), (5.0, 15.0, 25.0, 40.0))
    assert all(v is None for v in desired.values()), desired


def test_patch_span_adds_its_rotational_stiffness():
    """A foam patch of span s (four corners, a quarter of k each) adds k s^2 / 4 about y_B and
    z_B: frictionless, measured angles, yaw buckles near (K_R,z + K_I,z + k s^2 / 4) / x_T and
    pitch near (K_R,y + K_I,y + k s^2 / 4) / x_T (within 3 % below)."""
    params = with_overrides(PARAMS, YAW_FIRST)
    k, span = PARAMS.contact.stiffness_n_m, 0.08
    extra = k * span**2 / 4
    static_y, _ = hand_thresholds(YAW_FIRST, 2, PARAMS.inertia.izz0_kgm2)
    static_p, _ = hand_thresholds(YAW_FIRST, 1, PARAMS.inertia.iyy0_kgm2)
    pred_y, pred_p = static_y + extra / X_T, static_p + extra / X_T
    grid = tuple(float(f) for f in range(4, 44, 4))
    crit = st.critical_forces(params, st.StabilityCase(friction=0.0, projection="measured",
                                                       sensors="ideal",
                                                       overrides={"foam.patch_span_m": span}),
                              grid)
    assert pred_y * 0.97 < crit["yaw"] < pred_y * 1.005, (crit, pred_y)
    assert pred_p * 0.97 < crit["pitch"] < pred_p * 1.005, (crit, pred_p)
    rows = st.parameter_sweep(params, st.StabilityCase(friction=0.0, projection="measured",
                                                       sensors="ideal"), "span", (0.0, span),
                              grid)
    assert rows[1]["critical_N"]["yaw"] == pytest.approx(crit["yaw"], abs=0.02)
    assert rows[0]["critical_N"]["yaw"] < static_y


def test_creep_threshold_bracketed_by_long_simulated_runs():
    """The creep mode's threshold (the former regularised friction) bracketed by 300 s
    runs kicked sideways by 5 mm: the kick dies out at 0.75 f_c; at 1.35 f_c it grows into the
    slow limit cycle (the tip sliding some centimetres, the friction saturating at mu f_n)."""
    fc = st.critical_forces(PARAMS, st.StabilityCase(overrides=REGULARISED), FORCES)["creep"]
    runs = [st.simulate_push(PARAMS, st.StabilityCase(push_N=f * fc, overrides=REGULARISED), "y",
                             0.005, 300.0) for f in (0.75, 1.35)]
    late = [float(np.abs(r.deviation[r.t > 200.0]).max()) for r in runs]
    assert not runs[0].stopped and late[0] < 0.1 * 0.005
    assert runs[1].stopped or late[1] > 2.0 * 0.005


def test_more_latency_lowers_the_yaw_threshold():
    params = with_overrides(PARAMS, YAW_FIRST)
    base = st.StabilityCase(friction=0.0, projection="measured")
    rows = st.parameter_sweep(params, base, "latency", (0.0, 0.03), FORCES)
    assert rows[1]["critical_N"]["yaw"] < rows[0]["critical_N"]["yaw"] - 0.05


def test_bad_cases_are_refused_with_one_line():
    for case, word in [(st.StabilityCase(push_N=-1.0), "push force"),
                       (st.StabilityCase(plate_l_m=0.5), "plate"),
                       (st.StabilityCase(projection="body"), "projection"),
                       (st.StabilityCase(friction=-0.1), "friction")]:
        with pytest.raises(ComshiftInputError, match=word):
            st.check_case(PARAMS, case)
    with pytest.raises(ComshiftInputError, match="sweep"):
        st.parameter_sweep(PARAMS, st.StabilityCase(), "gravity", (1.0,))


def test_cli_json_table_csv_and_plot(tmp_path):
    png, csv = tmp_path / "s.png", tmp_path / "s.csv"
    out = subprocess.run(
        [sys.executable, "-m", "comshift", "analyze", "stability", "--forces", "4:12:3",
         "--friction", "0", "--projection", "measured", "--sensors", "ideal", "--json",
         "--plot", str(png), "--csv", str(csv)], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    assert data["inputs"]["projection"] == "measured"
    assert 5.0 < data["critical_N"]["yaw"] < 6.6  # paper's gains: (K_R,z + K_I,z)/x_T = 6.5 N
    assert png.stat().st_size > 1000 and csv.read_text().startswith("table,parameter")
    bad = subprocess.run([sys.executable, "-m", "comshift", "analyze", "stability",
                          "--forces", "5:1:3"], capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    bad = subprocess.run([sys.executable, "-m", "comshift", "analyze", "stability",
                          "--sweep", "params.contact.span_m=0.1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "span_m" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_mujoco_pinned_tip_measured_angles_buckle_at_the_closed_form():
    """MuJoCo's contact pins the tip: the body turns about it and the lateral impedance adds
    K_y x_T^2, so with the measured angles yaw buckles at (K_R,z + K_I,z + K_y x_T^2) / x_T
    (other gains than the paper's), within 3 %."""
    over = {"control.K_R": [5.0, 5.0, 2.0], "control.K_I": [0.0, 3.25, 1.0],
            "control.K_p": [22.0, 30.0, 80.0]}
    params = with_overrides(PARAMS, over)
    pred = (2.0 + 1.0 + 30.0 * X_T**2) / X_T
    grid = tuple(round(pred * f, 3) for f in (0.8, 0.95, 1.05, 1.2))
    crit = st.critical_forces(params, st.StabilityCase(engine="mujoco", projection="measured"),
                              grid)
    assert crit["yaw"] == pytest.approx(pred, rel=0.03), (crit, pred)
    # bracketed by MuJoCo runs kicked by 0.01 rad in yaw
    runs = [st.simulate_push(params, st.StabilityCase(push_N=f * crit["yaw"], engine="mujoco",
                                                      projection="measured"), "yaw", 0.01, 10.0)
            for f in (0.85, 1.15)]
    assert not runs[0].stopped and runs[0].amplification() < 0.5
    assert runs[1].stopped or runs[1].amplification() > 2.0


def test_mujoco_pinned_tip_desired_angles_have_no_yaw_threshold():
    """With the desired angles the rotor force turns with the body: no yaw threshold (yaw and
    pitch stable at 10, 25 and 40 N), while the measured reading buckles in yaw below 25 N."""
    for f in (10.0, 25.0, 40.0):
        lin = st.linearise(PARAMS, st.StabilityCase(push_N=f, engine="mujoco"))
        assert lin.growth("yaw") < 0 and lin.growth("pitch") < 0, (f, lin.rows()[:3])
    meas = st.linearise(PARAMS, st.StabilityCase(push_N=25.0, engine="mujoco",
                                                 projection="measured"))
    assert meas.growth("yaw") > 0


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_a_failed_plot_save_leaves_the_previous_figure_whole(tmp_path, monkeypatch):
    from conftest import assert_kept_whole, break_savefig

    # a result with nothing linearised (every force stopped) still draws its axes
    res = st.StabilityAnalysis(load_params(), st.StabilityCase(), (5.0, 10.0), [None, None],
                               {m: None for m in st.MODES}, [])
    path = tmp_path / "stability.png"
    st.plot_stability(res, str(path))
    old = path.read_bytes()
    assert old.startswith(b"\x89PNG")
    asked = break_savefig(monkeypatch)
    with pytest.raises(OSError, match="No space left"):
        st.plot_stability(res, str(path))
    assert_kept_whole(path, old, asked)


def test_the_growth_panel_draws_what_it_lists_in_a_range_that_fits(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from matplotlib import figure as mfig

    from conftest import capture_figures

    figs = capture_figures(monkeypatch, mfig)
    table = [{"push_N": f, "growth_1_s": {"x": -4.5, "y": -0.6 if f == 4.0 else None, "z": 0.0,
                                          "roll": -4.1, "pitch": -0.09, "yaw": -0.04,
                                          "creep": 0.0 if f > 4 else None}}
             for f in (4.0, 8.0, 12.0)]
    res = SimpleNamespace(growth_table=lambda: table, critical={m: None for m in st.MODES},
                          base=st.StabilityCase(), params=load_params(), sweeps=[])
    st.plot_stability(res, str(tmp_path / "s.png"))
    ax = figs[0].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["y", "z (on the zero line)", "pitch", "yaw", "creep (on the zero line)"]
    assert "not drawn: x (-4.5), roll (-4.1)" in ax.get_title()
    lo, hi = ax.get_ylim()
    assert lo == pytest.approx(-0.6 - 0.06) and hi == pytest.approx(0.06)
    for ln in ax.get_lines():  # every drawn mode has a point inside the axes
        y = np.asarray(ln.get_ydata(), float)
        if ln.get_label() in labels:
            assert (np.isfinite(y) & (y >= lo) & (y <= hi)).any()
