"""The vector environment on MuJoCo: N simulations in one mujoco.batch, equal to N single envs."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import data_equivalence  # noqa: E402

from comshift.envs import core  # noqa: E402
from comshift.envs.vector import ComshiftVectorEnv  # noqa: E402
from comshift.errors import ComshiftInputError  # noqa: E402
from test_envs import _single_run  # noqa: E402

#: hover cut to 0.4 s: 4 environment steps of 25 periods per episode.
TINY = {"phases.hover_nav.duration_s": 0.2, "phases.hover_int.duration_s": 0.2}
#: per-vehicle parameters that change the MjModel (mass, rotor limit) and the sensor rows.
DRAWS = ("thrust_max=uniform:6:12", "latency=uniform:0.005:0.04",
         "plant.mass.total_kg=uniform:2.9:3.4")
KW = {"scenario": "hover", "action": "residual", "engine": "mujoco", "sets": TINY,
      "draws": DRAWS, "periods": 25}


def _vector_run(venv, seed, actions):
    obs, info = venv.reset(seed=seed)
    assert venv.observation_space.contains(obs) and info["p_WB"].shape == (venv.num_envs, 3)
    got = [[np.r_[o.astype(float), 0.0, 0.0, 0.0]] for o in obs]
    for a in actions:
        obs, r, te, tr, info = venv.step(a)
        assert venv.observation_space.contains(obs)
        assert r.dtype == np.float64 and te.dtype == tr.dtype == np.bool_
        assert r.shape == te.shape == tr.shape == (venv.num_envs,)
        assert len(info["outcome"]) == venv.num_envs
        for i in range(venv.num_envs):
            got[i].append(np.r_[obs[i].astype(float), r[i], te[i], tr[i]])
    return np.array(got)


def test_mujoco_vector_env_equals_single_envs_step_for_step():
    n, steps = 3, 10
    venv = ComshiftVectorEnv(n, **KW)
    actions = np.random.default_rng(2).uniform(-1.0, 1.0, (steps, n, 4))
    got = _vector_run(venv, 21, actions)
    masses = {venv._vehicles[i].setup.plant_params.mass.total_kg for i in range(n)}
    assert len(masses) == n  # each simulation runs its own model
    ends = got[:, 1:, -2:].sum()
    assert ends >= 2 * n  # every slot ended (truncated) and restarted twice
    for i in range(n):
        want = np.array(_single_run(21 + i, KW, actions[:, i], steps))
        np.testing.assert_array_equal(got[i], want)


def test_mujoco_vector_env_is_deterministic_and_autoresets_next_step():
    n, steps = 2, 6
    actions = np.random.default_rng(4).uniform(-1.0, 1.0, (steps, n, 4))
    a = _vector_run(ComshiftVectorEnv(n, **KW), 5, actions)
    b = _vector_run(ComshiftVectorEnv(n, **KW), 5, actions)
    assert data_equivalence(a, b, exact=True)
    c = _vector_run(ComshiftVectorEnv(n, **KW), 6, actions)
    assert not np.array_equal(a[0, 1], c[0, 1])
    # NEXT_STEP: step 4 ends every episode (truncation), step 5 restarts with reward 0
    assert a[:, 4, -1].all() and not a[:, 4, -2].any()
    assert (a[:, 5, -3:] == 0.0).all()
    assert np.abs(a[:, 5, 0:3]).max() < 0.05  # e_p_W: a new episode, at its set point


def test_make_vec_builds_the_mujoco_vector_env():
    venv = gym.make_vec("comshift/Hover-v2", num_envs=2, vectorization_mode="vector_entry_point",
                        action="residual", engine="mujoco", sets=TINY, periods=50)
    assert isinstance(venv.unwrapped, ComshiftVectorEnv)
    obs, _ = venv.reset(seed=0)
    obs, r, te, _, _ = venv.step(np.zeros((2, 4)))
    assert obs.shape == (2, core.OBS_SIZE) and np.isfinite(r).all() and not te.any()


def test_mujoco_vector_env_refuses_a_model_of_another_layout():
    """A contact patch adds three foam carriers: that MjModel cannot join the batch."""
    venv = ComshiftVectorEnv(2, "push_map", "residual", engine="mujoco", periods=5)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 4)))
    with pytest.raises(ComshiftInputError, match="layout"):
        venv.reset(options={"reset_mask": np.array([True, False]),
                            "sets": {"params.foam.patch_span_m": 0.04}})
    # one rollout steps every simulation n_sub times: a 2 kHz vehicle cannot join 1 kHz ones
    with pytest.raises(ComshiftInputError, match="n_sub"):
        venv.reset(options={"reset_mask": np.array([False, True]),
                            "sets": {"physics_rate_hz": 2000.0}})


def test_mujoco_vector_env_hands_saturated_steps_to_the_bounded_allocator_as_single_envs():
    """4.2 N rotors barely hold the 30.6 N vehicle: the wrench residual saturates them and the
    bounded allocator (SciPy, in Python between kernel calls) runs for the batch's vehicles."""
    kw = {**KW, "sets": {**TINY, "allocator": "bounded", "thrust_max": 4.2}, "draws": (),
          "residual": "wrench"}
    n, steps = 2, 6
    venv = ComshiftVectorEnv(n, **kw)
    handed = []
    fix = venv._fix
    venv._fix = lambda ids: (handed.append(len(ids)), fix(ids))
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 5))
    got = _vector_run(venv, 3, actions)
    assert sum(handed) > 50
    for i in range(n):
        np.testing.assert_array_equal(got[i], np.array(_single_run(3 + i, kw, actions[:, i],
                                                                   steps)))


def _infos(info, i=None):
    """The outcome and the truth of an info (slot ``i`` of a vector env's), as a tuple."""
    pick = (lambda v: v) if i is None else (lambda v: v[i])
    return (str(pick(info["outcome"])), *[np.asarray(pick(info[k])).tolist()
                                           for k in core.INFO_FIELDS])


def _single_infos(seed, kw, actions):
    """The infos of a single env driven as a NEXT_STEP autoreset vector slot (None on the
    restart steps)."""
    from comshift.envs.single import ComshiftEnv

    env = ComshiftEnv(**kw, record=False)
    env.reset(seed=seed)
    out, done = [], False
    for a in actions:
        if done:
            env.reset()
            out.append(None)
            done = False
            continue
        _, _, te, tr, info = env.step(a)
        out.append(_infos(info))
        done = te or tr
    return out


def test_mujoco_vector_env_equals_single_envs_through_physics_warnings():
    """A stiff wall makes MuJoCo's accelerations blow up (``mjWARN_BADQACC``) within the first
    periods, the stiffer the sooner; a soft one does not. The vector env must end each warned
    vehicle where the single env ends it: same last observation (its ``time`` is the control
    step the run stopped at), reward, termination and truth (the data after the step that
    warned), then restart it alike (the slot's warning counters start again at 0)."""
    kw = {"scenario": "push_map", "action": "high", "action_scale": "physical",
          "engine": "mujoco", "periods": 2,
          "draws": ("stiffness=loguniform:1e4:1e10",)}
    n, steps = 4, 8
    venv = ComshiftVectorEnv(n, **kw)
    lo, hi = venv.task.action_low_high
    actions = np.random.default_rng(1).uniform(lo, hi, (steps, n, lo.size))
    got = _vector_run(venv, 40, actions)
    infos = []
    venv.reset(seed=40)
    restart = np.zeros(n, bool)
    for a in actions:
        _, _, te, tr, info = venv.step(a)
        infos.append([None if restart[i] else _infos(info, i) for i in range(n)])
        restart = te | tr
    outcomes = [[x[0] for x in row if x is not None] for row in infos]
    assert sum(o.count("physics_warning") for o in outcomes) >= 3  # some after restarts
    assert "running" in outcomes[-1]  # and a vehicle that never warned
    for i in range(n):
        want = np.array(_single_run(40 + i, kw, actions[:, i], steps))
        np.testing.assert_array_equal(got[i], want)
        assert [row[i] for row in infos] == _single_infos(40 + i, kw, actions[:, i])
