"""The examples in examples/: they run, and do what their docstrings say."""

import sys
from pathlib import Path

import numpy as np
import pytest

from comshift.params import load_params
from comshift.scenarios import load_scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve

sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))

from prioritised_allocator import PrioritisedAllocator

SATURATING = {"params.rotor.omega_max_rad_s": 680.0, "phases.3.duration_s": 6.0}


def test_prioritised_allocator_stays_in_the_box_and_is_exact_when_feasible():
    from comshift.control.allocation import Allocator

    p = load_params()
    alloc, ref = PrioritisedAllocator(p), Allocator(p)
    lam_max = p.rotor.omega_max_rad_s**2
    m_g = p.mass.total_kg * p.gravity_m_s2
    # feasible hover wrench at a = 0: reproduced (weights do not matter when the fit is exact)
    w = np.array([0.0, 0.0, m_g, 0.0, 0.0, 0.0])
    lam = alloc.allocate(0.0, w)
    np.testing.assert_allclose(ref.achieved(0.0, lam), w, atol=1e-3 * m_g)
    # an infeasible demand: within the box, and the heavy F_z row kept better than pinv's clip
    w = np.array([25.0, 0.0, 1.6 * m_g, 0.5, 1.0, 0.2])
    lam = alloc.allocate(0.3, w)
    assert lam.min() >= 0 and lam.max() <= lam_max
    clip = ref.allocate(0.3, w).lambda_cmd
    err = lambda lam: np.abs(ref.achieved(0.3, lam) - w)  # noqa: E731
    assert err(lam)[2] <= err(clip)[2] + 1e-9


def test_prioritised_allocator_against_the_paper_on_a_saturating_push():
    """5.55 N rotors at dp = 0.8 m: clipping the pseudo-inverse pushes less and tilts more."""
    scn = load_scenario("sensitivity-v1")
    paper = run(resolve(scn, sets=SATURATING, engine="reference"), observer=False)
    prio = run(resolve(scn, sets=SATURATING, engine="reference", allocator=PrioritisedAllocator),
               observer=False)
    p0 = next(p for p in paper.summary["phases"] if p["name"] == "push")
    p1 = next(p for p in prio.summary["phases"] if p["name"] == "push")
    assert p0["saturated_fraction"] > 0.5  # the comparison is about saturation
    assert p1["f_contact_mean_N"] > p0["f_contact_mean_N"] + 0.5
    assert p1["att_rmse_rad"] < 0.8 * p0["att_rmse_rad"]


def test_learn_plate_schedule_paired_tests_by_hand():
    """The worked example's paired tests against exact binomial sums written out here: McNemar
    counts only the discordant draws, the sign test drops ties, both two-sided."""
    from math import comb

    from learn_plate_schedule import mcnemar_exact, paired_push_tests

    a = np.array([True] * 150 + [False] * 2 + [True] * 8)
    b = np.array([True] * 150 + [True] * 2 + [False] * 8)  # 8 draws only a, 2 only b
    got = mcnemar_exact(a, b)
    tail = sum(comb(10, i) for i in range(0, 3)) / 2**10  # P(X <= 2), X ~ B(10, 1/2)
    assert (got["a_only"], got["b_only"]) == (8, 2)
    assert got["p"] == pytest.approx(2 * tail, rel=1e-12)
    assert mcnemar_exact(a, a)["p"] == 1.0
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    t = paired_push_tests(x + np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.0]), x)  # one tie
    assert (t["a_higher"], t["b_higher"]) == (5, 0)
    assert t["sign_p"] == pytest.approx(2 / 2**5, rel=1e-12)
    assert t["median_diff_N"] == pytest.approx(0.5)


def test_gust_causes_the_tip_held_by_friction_survives_the_gust_that_flips():
    """examples/gust_causes.py's finding at the full push (MuJoCo): with the wall's mu 0.4 the
    fault matrix's 10 N gust slides the tip and flips the vehicle; with mu 1.0 (the tip held)
    the same gust is ridden out; the metrics read the run's log (sliding share, push kept)."""
    from gust_causes import STUDY, gust_metrics

    from comshift.model.push import static_push_force_n
    from comshift.sim.faults import schedule
    from comshift.sweep.faults import cells, load_fault_study

    study = load_fault_study(STUDY)
    scn = load_scenario(study.scenario)
    cell = next(c for c in cells(study, scn) if c.spec.kind == "force"
                and c.spec.at != "tip" and c.moment == "full_push")
    fscn = scn.model_copy(update={"faults": [cell.spec]})
    t0 = schedule(fscn)[0].t_start_s
    rows = {}
    for mu in (0.4, 1.0):
        res = run(resolve(fscn, engine="mujoco", seed=study.seed,
                          sets={"params.contact.friction": mu}), observer=False)
        rows[mu] = gust_metrics(res, t0, f_ref=float("nan"))
    assert rows[0.4]["outcome"] == "flipped" and rows[0.4]["sliding_share"] > 0.1
    assert rows[1.0]["outcome"] == "complete" and rows[1.0]["sliding_share"] < 0.02
    c = load_params().control
    f_full = static_push_force_n(1.2, c.K_p[0], load_params().contact.stiffness_n_m)
    assert rows[1.0]["push_kept_N"] > 0.8 * f_full  # most of the full push (dp 1.2 m) is kept
