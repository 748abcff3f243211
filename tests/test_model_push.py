"""The static push relation (comshift.model.push) and the ``target_force`` alias."""

from __future__ import annotations

import numpy as np
import pytest

from comshift.errors import ComshiftInputError
from comshift.model.push import series_stiffness_n_m, set_point_depth_m, static_push_force_n
from comshift.params import load_params
from comshift.sim.setup import derived_notes, resolve


def test_closed_form_and_round_trip():
    # the springs in series: 1 / (1/22 + 1/3000) = 21.8399... N/m
    assert series_stiffness_n_m(22.0, 3000.0) == pytest.approx(1.0 / (1 / 22 + 1 / 3000), rel=1e-15)
    dp = np.linspace(0.0, 2.0, 9)
    f = static_push_force_n(dp, 22.0, 3000.0)
    np.testing.assert_allclose(f, 22.0 * dp / (1.0 + 22.0 / 3000.0), rtol=1e-15)
    np.testing.assert_allclose(set_point_depth_m(f, 22.0, 3000.0), dp, rtol=1e-14, atol=1e-15)
    # a rigid foam leaves K_x dp; a soft one halves it when k = K_x
    assert static_push_force_n(1.0, 22.0, 1e12) == pytest.approx(22.0, rel=1e-9)
    assert static_push_force_n(1.0, 22.0, 22.0) == pytest.approx(11.0, rel=1e-15)
    with pytest.raises(ValueError, match="K_x"):
        static_push_force_n(1.0, 0.0, 3000.0)


def test_target_force_sets_the_dp_alias_phase():
    s = resolve("push_map_fast", sets={"target_force": 30})
    # the hand computation: 30 N (1/22 + 1/3000) = 1.3736 m
    assert s.derived == {"phases.4.dp_m": pytest.approx(30 * (1 / 22 + 1 / 3000), rel=1e-11)}
    assert s.scenario.phases[4].dp_m == s.derived["phases.4.dp_m"]
    assert "1.374 m" in derived_notes(s)[0]
    # the wall's stiffness and the controller's K_x are the ones used
    s2 = resolve("push_map_fast", sets={"target_force": 30, "stiffness": 12000.0,
                                        "controller.control.K_p.0": 40.0})
    assert s2.scenario.phases[4].dp_m == pytest.approx(30 * (1 / 40 + 1 / 12000), rel=1e-11)
    p = load_params(None)
    assert static_push_force_n(s.scenario.phases[4].dp_m, p.control.K_p[0],
                               p.contact.stiffness_n_m) == pytest.approx(30.0, rel=1e-11)


@pytest.mark.parametrize("sets, match", [
    ({"target_force": -3}, "target_force = -3: must be a positive number"),
    ({"target_force": "x"}, "target_force = 'x'"),
    ({"target_force": 3, "dp": 1.0}, "both set phases.4.dp_m"),
])
def test_target_force_errors_are_one_line(sets, match):
    with pytest.raises(ComshiftInputError, match=match) as exc:
        resolve("push_map_fast", sets=sets)
    assert "\n" not in str(exc.value)


def test_sweep_passes_target_force_to_each_run():
    from comshift.sweep.spec import make_sweep

    defn = make_sweep("push_map_fast", ["target_force=10,20"], sets=["stiffness=12000"])
    runs = defn.runs()
    assert [r.spec.overrides["target_force"] for r in runs] == [10, 20]
    with pytest.raises(ComshiftInputError, match="both set"):
        make_sweep("push_map_fast", ["target_force=10,20"], sets=["dp=0.5"])


def test_simulated_steady_push_holds_the_target_force():
    """A steady push on the reference plant holds K_x dp / (1 + K_x / k) within 2 %.

    Measured: 15.03 N for 15 N (the relation leaves out friction and the vehicle's pitch).
    """
    from comshift.sim.run import run

    s = resolve("push_map_fast", sets={"target_force": 15.0}, engine="reference")
    res = run(s, observer=False)
    assert res.summary["outcome"] == "complete"
    hold = next(p for p in res.summary["phases"] if p["name"] == "hold")
    assert hold["f_contact_mean_N"] == pytest.approx(15.0, rel=0.02)
