"""Fleet variations on MuJoCo: the perturbed friction reaches every foam carrier of a patch."""

from __future__ import annotations

import numpy as np
import pytest

from comshift.sim.fleet import Fleet, friction_geoms, perturbed_setup, variations
from comshift.sim.log import LOG
from comshift.sim.mujoco_model import tip_names
from comshift.sim.run import pack_vehicle
from comshift.sim.setup import resolve
from conftest import push_scenario


@pytest.mark.parametrize("span", [0.0, 0.2])
def test_perturbed_friction_is_on_every_tip_geom_as_in_the_vehicle_built_alone(span):
    """Fleet.perturbed writes one friction per simulation on the shared model; the vehicle
    built from :func:`perturbed_setup` compiles its own MJCF with that friction: the two
    models must agree on the tip and every patch corner (MuJoCo's contact takes the larger
    friction of the two geoms, so one corner left nominal would keep the nominal friction)."""
    setup = resolve(push_scenario(hold=2.0), engine="mujoco",
                    sets={"params.foam.patch_span_m": span})
    n = 3
    fleet = Fleet.perturbed(setup, n, seed=7, spread=0.3)
    batch = fleet.mujoco_batch(np.zeros((n, 1, LOG.size)))
    got = batch.batch.expanded("geom_friction")
    model = fleet.base.plant.model
    names = tip_names(4 if span else 1)
    ids = friction_geoms(model, len(names))
    assert sorted(ids) == sorted([model.geom(nm).id for nm in [*names, "wall"]])
    var = variations(n, seed=7, spread=0.3)
    assert np.ptp(var["friction"]) > 0.05  # the vehicles differ
    for i in range(n):
        alone = pack_vehicle(perturbed_setup(setup, i, var), record=False).plant.model
        for nm in [*names, "wall"]:
            g = model.geom(nm).id
            assert got[i, g, 0] == pytest.approx(alone.geom_friction[alone.geom(nm).id, 0],
                                                 rel=1e-9), nm  # MJCF: 10 digits


def test_fleet_and_single_runs_agree_through_a_mujoco_warning():
    """A stiff wall makes MuJoCo's accelerations blow up (``mjWARN_BADQACC``) in the first
    control periods, the stiffer the sooner; the default wall does not. A Fleet vehicle and
    the single run of its setup end alike: outcome, its time, the log's length and rows; and
    both kernels leave the vehicle at control step ``rows`` (the period that warned counts as
    run, as one that ends flipped or diverged does), which the environments' time reads."""
    from comshift.sim import loop as lp
    from comshift.sim.log import COLUMNS
    from comshift.sim.run import run, stepper

    scn = push_scenario(hold=1.5)
    setups = [resolve(scn, engine="mujoco", sets=sets)
              for sets in ({"stiffness": 1e10}, {"stiffness": 1e8}, {})]
    fleet = Fleet.from_setups(setups, record=True)
    res = fleet.run()
    assert res.outcome == ["physics_warning", "physics_warning", "complete"]
    ls = fleet.vehs[:, lp.V.ls:lp.V.ls + lp.VN.ls]
    np.testing.assert_array_equal(ls[:, lp.LS.k], ls[:, lp.LS.rows])
    rows = []
    for i, setup in enumerate(setups):
        single = run(setup, observer=False)
        s = single.summary
        assert res.outcome[i] == s["outcome"]
        n = len(single.log)
        rows.append(n)
        assert res.sim_time_s[i] * fleet.ctrl_rate == pytest.approx(n, abs=1e-9)
        assert res.sim_time_s[i] == pytest.approx(s["sim_time_s"], abs=1e-12)
        if s["outcome"] == "physics_warning":
            assert res.outcome_time_s[i] == pytest.approx(s["outcome_time_s"], abs=1e-12)
        np.testing.assert_allclose(res.logs[i][:n], single.log[COLUMNS].to_numpy(dtype=float),
                                   rtol=0, atol=1e-9)
        assert np.isnan(res.logs[i][n:]).all()
        # the single kernel, driven as run() drives it, stops at the same control step
        veh = pack_vehicle(setup, record=False)
        advance = stepper(veh, np.zeros((1, LOG.size)), 25)
        while veh.row[lp.V.ls + lp.LS.done] == 0.0:
            advance(veh.n_ctrl)
        assert veh.row[lp.V.ls + lp.LS.k] == veh.row[lp.V.ls + lp.LS.rows] == n
    assert rows[0] < rows[1] < 10 < rows[2]  # the stiffer wall warns sooner


def test_warned_step_names_the_physics_step_mujoco_warned_at():
    """A real ``mujoco.batch`` rollout, started 0..n_sub-1 steps before a stiff wall's
    ``mjWARN_BADQACC``, at the state's own time and at time 0 (the first steps of an episode,
    where the time MuJoCo restarts from after its reset is the one due)."""
    import mujoco
    import mujoco.batch as mjb

    from comshift.sim.fleet import warned_step

    setup = resolve(push_scenario(hold=1.5), engine="mujoco", sets={"stiffness": 1e10})
    plant = pack_vehicle(setup, record=False).plant
    m, d = plant.model, plant.data
    spec, t_spec = mujoco.mjtState.mjSTATE_INTEGRATION, mujoco.mjtState.mjSTATE_TIME
    states = []  # the state before each step, up to the one that warns
    d.ctrl[:] = 0.0
    while len(states) < 100:
        st = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, st, spec)
        states.append(st)
        n0 = d.warning.number.sum()
        mujoco.mj_step(m, d)
        if d.warning.number.sum() > n0:
            break
    w, n_sub = len(states) - 1, 4
    assert n_sub <= w < 99
    b = mjb.Batch(m, 1, nthread=1)
    for j in range(n_sub):
        for t0 in (states[w - j][0], 0.0):
            st = states[w - j].copy()
            st[0] = t0
            b.state[0] = st
            b.warning[0] = 0
            rec = b.rollout(n_sub, np.zeros((1, n_sub, m.nu)), record=("qpos", "qvel", t_spec))
            assert b.warning[0, :, 1].sum() == 1
            got = warned_step(rec[t_spec][0], rec["qpos"][0], rec["qvel"][0], t0, m.opt.timestep)
            assert got == j, (j, t0)
