"""Closed-loop behaviour on the reference plant: the paper's controller over the paper's model."""

import numpy as np
import pandas as pd
import pytest

from comshift.model.wrench import BACK, FRONT
from comshift.params import load_params
from comshift.scenarios import load_scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve
from conftest import phase, push_scenario

P = load_params()
ENGINE = "reference"


def test_hover_holds_position_without_steady_error():
    res = run(resolve(load_scenario("hover"), engine=ENGINE))
    assert res.summary["outcome"] == "complete"
    for name in ("hover_nav", "hover_int"):
        ph = phase(res.summary, name)
        assert ph["pos_rmse_m"] < 0.005, name
    # the mean error over the last second: no bias (integral terms, gravity compensation)
    last = res.log[res.log.t_s > res.log.t_s.max() - 1.0]
    err = last[["p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m"]].mean().to_numpy() - [0, 0, 1]
    assert np.all(np.abs(err) < 0.002)


@pytest.fixture(scope="module")
def steps():
    return run(resolve(load_scenario("steps"), engine=ENGINE))


def test_position_steps_settle_with_bounded_overshoot(steps):
    """x is directly actuated (tilt): the closed loop m e'' + D e' + K e = 0 gives the textbook
    overshoot exp(-pi zeta / sqrt(1 - zeta^2)); y goes through the roll loop (more overshoot,
    still bounded); z is overdamped with the paper's gains (zeta = 1.42)."""
    log, s = steps.log, steps.summary
    assert s["outcome"] == "complete"
    m = P.mass.total_kg
    zeta = [P.control.D[i] / (2 * np.sqrt(P.control.K_p[i] * m)) for i in range(3)]
    ideal_x = np.exp(-np.pi * zeta[0] / np.sqrt(1 - zeta[0] ** 2))  # 0.095
    assert zeta[2] > 1.0
    bounds = {"step_x": (ideal_x - 0.04, ideal_x + 0.04), "step_y": (0.0, 0.4),
              "step_z": (-0.01, 0.02)}
    for name, axis, start, target in [("step_x", "x", 0.0, 0.5), ("step_y", "y", 0.0, 0.5),
                                      ("step_z", "z", 1.0, 1.5)]:
        ph = phase(s, name)
        seg = log[(log.t_s >= ph["t_start_s"]) & (log.t_s < ph["t_end_s"])]
        x = seg[f"p_WB_W_{axis}_m"].to_numpy()
        overshoot = (x.max() - target) / (target - start)
        lo, hi = bounds[name]
        assert lo <= overshoot <= hi, (name, overshoot)
        assert abs(x[-1] - target) < 0.01, (name, x[-1])


def test_pitch_and_yaw_tracked_while_hovering(steps):
    """5-DoF: pitch follows its set point while x stays put (the tilt supplies F_x).

    The paper's integral e_I = int(e_w + c2 e_R) starts each step with a bias -K_I e_R(0) that
    unwinds with time constant (K_R + K_I) / (c2 K_I): 3.2 s in pitch, 8.8 s in yaw, hence the
    tolerances at the end of the phases.
    """
    log, s = steps.log, steps.summary
    ph = phase(s, "pitch")
    seg = log[(log.t_s >= ph["t_end_s"] - 0.5) & (log.t_s < ph["t_end_s"])]
    assert seg.rpy_WB_pitch_rad.mean() == pytest.approx(np.radians(10.0), abs=np.radians(1.5))
    whole = log[(log.t_s >= ph["t_start_s"]) & (log.t_s < ph["t_end_s"])]
    assert np.abs(whole.p_WB_W_x_m).max() < 0.1
    assert np.abs(seg.p_WB_W_x_m).max() < 0.03
    # the back rotors tilt against the pitch so that the horizontal thrust cancels:
    # T_f sin(theta) + T_b sin(theta + a) = 0 (about a = -2 theta for an even split)
    T = P.rotor.k_t * seg[[f"omega_{i}_rad_s" for i in range(1, 9)]].to_numpy() ** 2
    Tf, Tb = T[:, FRONT].sum(1).mean(), T[:, BACK].sum(1).mean()
    th, a = seg.rpy_WB_pitch_rad.mean(), seg.tilt_rad.mean()
    assert a < -1.5 * th
    assert Tf * np.sin(th) + Tb * np.sin(th + a) == pytest.approx(0.0, abs=0.3)
    ph = phase(s, "yaw")
    seg = log[(log.t_s >= ph["t_end_s"] - 0.5) & (log.t_s < ph["t_end_s"])]
    assert seg.rpy_WB_yaw_rad.mean() == pytest.approx(np.radians(30.0), abs=np.radians(2.5))
    assert not seg.rotor_saturated.any()


def test_mode_switch_is_bumpless(steps):
    log = steps.log
    k = int(np.argmax(log.mode_interaction.to_numpy()))
    assert k > 0
    cmd = log[[f"omega_cmd_{i}_rad_s" for i in range(1, 9)]].to_numpy()
    thrust = (P.rotor.k_t * cmd**2).sum(axis=1)
    jump = abs(thrust[k] - thrust[k - 1])
    typical = np.abs(np.diff(thrust[k - 20:k])).max() + 0.2
    assert jump < typical + 0.5, (jump, typical)
    rpy = log[["rpy_WD_roll_rad", "rpy_WD_pitch_rad"]].to_numpy()
    assert np.abs(rpy[k] - rpy[k - 1]).max() < np.radians(0.5)


@pytest.mark.parametrize("dp", [0.2, 0.6])
def test_push_force_equals_impedance_prediction(dp):
    """Steady contact force K_x dp, reduced by the foam's compliance: K dp / (1 + K/k)."""
    res = run(resolve(push_scenario(dp=dp, hold=8.0), engine=ENGINE))
    assert res.summary["outcome"] == "complete", res.summary["outcome_message"]
    ph = phase(res.summary, "push")
    K, k = P.control.K_p[0], P.contact.stiffness_n_m
    expected = K * dp / (1.0 + K / k)
    assert ph["f_contact_mean_N"] == pytest.approx(expected, rel=0.05)
    assert ph["contact_fraction"] == 1.0


def test_plate_forward_keeps_contact_and_shifts_load_to_front():
    res = run(resolve(push_scenario(plate=0.18, dp=0.6, sensors="ideal"), engine=ENGINE))
    s, log = res.summary, res.log
    assert s["outcome"] == "complete", s["outcome_message"]
    ph = phase(s, "plate")
    assert ph["contact_fraction"] == 1.0
    assert ph["plate_l_m"] == pytest.approx(0.18, abs=1e-3)
    seg = log[log.t_s >= ph["stats_from_s"]]
    om = seg[[f"omega_{i}_rad_s" for i in range(1, 9)]].to_numpy()
    T = P.rotor.k_t * om**2
    Tf, Tb = T[:, FRONT].sum(1).mean(), T[:, BACK].sum(1).mean()
    a = seg.tilt_rad.mean()
    m, g, L = P.mass.total_kg, P.gravity_m_s2, P.geometry.arm_x_m
    d = P.com_ratio * 0.18
    # static analysis (erratum 2): T_f - T_b cos a = m g d / L and T_f + T_b cos a = m g
    assert Tf - Tb * np.cos(a) == pytest.approx(m * g * d / L, rel=0.05)
    assert Tf + Tb * np.cos(a) == pytest.approx(m * g, rel=0.02)
    assert Tb * np.sin(a) == pytest.approx(ph["f_contact_mean_N"], rel=0.03)
    # compared with the push before the plate moved, the back rotors carry less weight
    before = phase(s, "push")
    seg0 = log[(log.t_s >= before["stats_from_s"]) & (log.t_s < before["t_end_s"])]
    T0 = P.rotor.k_t * seg0[[f"omega_{i}_rad_s" for i in range(1, 9)]].to_numpy() ** 2
    assert T0[:, FRONT].sum(1).mean() < Tf - 2.0


def test_same_seed_gives_identical_logs():
    a = run(resolve(push_scenario(dp=0.4, hold=3.0, seed=3), engine=ENGINE))
    b = run(resolve(push_scenario(dp=0.4, hold=3.0, seed=3), engine=ENGINE))
    pd.testing.assert_frame_equal(a.log, b.log)
    c = run(resolve(push_scenario(dp=0.4, hold=3.0, seed=4), engine=ENGINE))
    assert not a.log.equals(c.log)  # the seed drives the sensor noise


# --- plug-in control (issue 14) -------------------------------------------------------------
EXAMPLES = __import__("pathlib").Path(__file__).parents[1] / "examples"
SATURATING = {"params.rotor.omega_max_rad_s": 680.0, "phases.3.duration_s": 4.0}


def test_paper_controller_as_a_plugin_reproduces_the_compiled_run_exactly():
    """The Python hand-off path with the paper's own Controller gives the very same log."""
    from comshift.control.controller import Controller

    scn = push_scenario(dp=0.6, hold=3.0)
    base = run(resolve(scn, engine=ENGINE), observer=False)
    plug = run(resolve(scn, engine=ENGINE, controller=Controller), observer=False)
    assert base.summary["outcome"] == "complete"
    pd.testing.assert_frame_equal(base.log, plug.log, check_exact=True)
    assert plug.summary["provenance"]["controller"].endswith("controller:Controller")


def test_plugin_allocator_identical_to_pinv_reproduces_the_default_log():
    """Clipped pseudo-inverse as a plug-in: the same log, over steps that were handed over."""
    spec = f"{EXAMPLES / 'prioritised_allocator.py'}:ClippedPinvAllocator"
    scn = load_scenario("sensitivity-v1")
    base = run(resolve(scn, sets=SATURATING, engine=ENGINE), observer=False)
    plug = run(resolve(scn, sets=SATURATING, engine=ENGINE, allocator=spec), observer=False)
    assert base.log.rotor_saturated.sum() > 100  # the plug-in really ran
    pd.testing.assert_frame_equal(base.log, plug.log, check_exact=True)


def test_plugin_controller_output_drives_the_vehicle():
    """A controller of one's own is what flies: all rotors off makes the vehicle fall at g."""

    class Off:
        def __init__(self, params, **options):
            self.options = options

        def reset(self, est=None, mode=None):
            pass

        def step_rows(self, est, ref, out):
            pass  # out was zeroed: every rotor commanded to 0 rad/s

    sc = load_scenario("hover")
    res = run(resolve(sc, engine=ENGINE, sets={"phases.0.duration_s": 0.3},
                      controller=Off), observer=False)
    t, z = res.log.t_s.to_numpy(), res.log.p_WB_W_z_m.to_numpy()
    assert (res.log[[f"omega_cmd_{i}_rad_s" for i in range(1, 9)]].to_numpy() == 0).all()
    # free fall after the motors spin down (time constant 0.03 s): z drops by about g t^2 / 2
    assert z[0] - z[-1] > 0.5 * 9.81 * (t[-1] - 0.1) ** 2 * 0.8


def test_bad_plugins_are_one_line_errors():
    from comshift.errors import ComshiftInputError

    scn = push_scenario()
    for spec, msg in (("nomodule_xyz:A", "cannot import"), ("comshift.control:Nope", "has no"),
                      ("nocolon", "expected module:Class")):
        with pytest.raises(ComshiftInputError, match=msg):
            resolve(scn, controller=spec)
    with pytest.raises(ComshiftInputError, match="give one"):
        resolve(scn, controller="comshift.control.controller:Controller",
                allocator="comshift.control.allocation:Allocator")
