"""The environments as the learning libraries expect them: Gymnasium's vector semantics checked
against its own SyncVectorEnv, the spaces against both checkers, the SB3 VecEnv against SB3's
DummyVecEnv."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

import comshift.envs  # noqa: E402
from comshift.envs import core  # noqa: E402
from comshift.envs.single import ComshiftEnv  # noqa: E402
from comshift.envs.vector import ComshiftVectorEnv  # noqa: E402
from comshift.errors import ComshiftInputError  # noqa: E402
from test_envs import SHORT  # noqa: E402

#: push_map shortened, 250 periods a step: episodes of a few steps; pushes deep enough to
#: saturate end in ``saturated`` (terminated), the others at the scenario's end (truncated).
KW = {"scenario": "push_map", "action": "high", "sets": SHORT, "periods": 250,
      "draws": ("friction=uniform:0.2:0.8", "thrust_max=uniform:6:12")}
INTERFACES = [("push_map", "high", {}), ("push_map", "residual", {}),
              ("push_map", "residual", {"residual": "wrench"}), ("push_map", "low", {}),
              ("hover", "high", {}), ("hover", "residual", {}),
              ("hover", "residual", {"residual": "wrench"}), ("hover", "low", {})]


def _actions(n, steps, seed=5):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.0, 1.0, (steps, n, 2)).astype(np.float32)
    a[:, :, 0] = rng.uniform(-0.4, 0.8, (steps, n))  # dp 0.5 to 2 m: some saturate
    return a


def _sync(n, mode):
    return SyncVectorEnv([lambda: ComshiftEnv(**KW, record=False) for _ in range(n)],
                         autoreset_mode=mode)


def _same_info(got, want, keys):
    """Same masks, same values where the mask says the slot has the key (Gymnasium's rule)."""
    for k in keys:
        m = want[f"_{k}"]
        np.testing.assert_array_equal(got[f"_{k}"], m, err_msg=f"_{k}")
        np.testing.assert_array_equal(np.asarray(got[k])[m].tolist(),
                                      np.asarray(want[k])[m].tolist(), err_msg=k)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_is_gymnasiums_sync_vector_env_of_single_envs(mode):
    """Observations, rewards, ends, outcome, running, truth and (same-step) final_obs and
    final_info as Gymnasium's own SyncVectorEnv gives them over single environments."""
    n, steps = 3, 30
    ours, ref = ComshiftVectorEnv(n, **KW, autoreset_mode=mode), _sync(n, mode)
    assert ours.metadata["autoreset_mode"] == mode == ref.metadata["autoreset_mode"]
    o1, i1 = ours.reset(seed=3)
    o2, i2 = ref.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    _same_info(i1, i2, ["outcome", "p_WB", "action_low", "action_high"])
    ends = {"terminated": 0, "truncated": 0}
    for a in _actions(n, steps):
        got, want = ours.step(a), ref.step(a)
        for x, y in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert got[0].dtype == np.float32 and got[2].dtype == got[3].dtype == np.bool_
        ends["terminated"] += int(got[2].sum())
        ends["truncated"] += int(got[3].sum())
        gi, wi = got[4], want[4]
        _same_info(gi, wi, ["outcome", "f_n", "p_WB", "in_contact"])
        applied = wi.get("_action_physical", np.zeros(n, bool))  # none on NEXT_STEP restarts
        np.testing.assert_array_equal(gi["_action_physical"], applied)
        if applied.any():
            np.testing.assert_array_equal(gi["action_physical"][applied],
                                          wi["action_physical"][applied])
        ended = got[2] | got[3]
        if mode == AutoresetMode.NEXT_STEP:
            np.testing.assert_array_equal(gi["running"], ~ended)
            assert all(o == "running" for o in gi["outcome"][~ended])
            assert not any(o == "running" for o in gi["outcome"][ended])
        else:  # the returned slots are the new episodes; the ended ones in final_*
            assert gi["running"].all() and (gi["outcome"] == "running").all()
            assert ("final_obs" in gi) == ("final_obs" in wi) == bool(ended.any())
            if ended.any():
                np.testing.assert_array_equal(gi["_final_obs"], wi["_final_obs"])
                np.testing.assert_array_equal(gi["_final_obs"], ended)
                for i in range(n):
                    if ended[i]:
                        np.testing.assert_array_equal(gi["final_obs"][i], wi["final_obs"][i])
                    else:
                        assert gi["final_obs"][i] is None is wi["final_obs"][i]
                _same_info(gi["final_info"], wi["final_info"], ["outcome", "f_n", "p_WB",
                                                                "action_physical"])
                _same_info(gi, wi, ["action_low", "action_high"])  # the new episodes' start
                outs = gi["final_info"]["outcome"][ended]
                assert not any(o == "running" for o in outs)
    assert ends["terminated"] >= 2 and ends["truncated"] >= 2, ends  # both kinds of end


def test_reset_mask_resets_only_the_masked_slots_as_sync_vector_env():
    """Masked slots start a new episode (seeded again where a seed is given), the others go on
    untouched; then both vector envs keep stepping alike."""
    n = 3
    ours, ref = ComshiftVectorEnv(n, **KW), _sync(n, AutoresetMode.NEXT_STEP)
    ours.reset(seed=7)
    ref.reset(seed=7)
    acts = _actions(n, 6, seed=1)
    a = np.tile([0.9, 0.5], (n, 1)).astype(np.float32)  # hold, no saturation
    obs = ours.step(a)[0]
    ref.step(a)
    mask = np.array([False, True, False])
    row0 = ours.vehs[0].copy()
    o1, i1 = ours.reset(seed=[None, 100, None], options={"reset_mask": mask})
    o2, _ = ref.reset(seed=[None, 100, None], options={"reset_mask": mask.copy()})
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(ours.vehs[0], row0)  # slot 0 untouched
    np.testing.assert_array_equal(o1[[0, 2]], obs[[0, 2]])
    assert o1[1, -1] == 0.0 and obs[1, -1] > 0.0  # slot 1 at its episode's start
    np.testing.assert_array_equal(i1["_p_WB"], mask)
    fresh = ComshiftEnv(**KW, record=False)
    np.testing.assert_array_equal(o1[1], fresh.reset(seed=100)[0])
    for a in acts:
        for x, y in zip(ours.step(a)[:4], ref.step(a)[:4], strict=True):
            np.testing.assert_array_equal(x, y)


def test_disabled_autoreset_needs_a_masked_reset():
    env = ComshiftVectorEnv(2, "hover", "residual", periods=25, autoreset_mode="Disabled",
                            sets={"phases.hover_nav.duration_s": 0.2,
                                  "phases.hover_int.duration_s": 0.2})
    env.reset(seed=0)
    for _ in range(4):
        _, _, te, tr, info = env.step(np.zeros((2, 4)))
    assert tr.all() and list(info["outcome"]) == ["complete", "complete"]
    with pytest.raises(ComshiftInputError, match="DISABLED"):
        env.step(np.zeros((2, 4)))
    env.reset(options={"reset_mask": np.array([True, True])})
    _, r, te, tr, _ = env.step(np.zeros((2, 4)))
    assert not (te | tr).any() and np.all(r < 0)


def test_too_many_envs_and_bad_reset_options_are_one_line_input_errors():
    with pytest.raises(ComshiftInputError) as exc:
        gym.make_vec("comshift/Push-v2", num_envs=10**6)
    msg = str(exc.value)
    assert "num_envs = 1000000" in msg and str(core.MAX_ENVS) in msg and "\n" not in msg
    for bad in (0, -1, 2.0, True, "4"):
        with pytest.raises(ComshiftInputError, match="num_envs"):
            ComshiftVectorEnv(bad)
    with pytest.raises(ComshiftInputError, match="autoreset_mode"):
        ComshiftVectorEnv(2, autoreset_mode="sometimes")
    venv = ComshiftVectorEnv(2, **KW)
    with pytest.raises(ComshiftInputError, match="first reset"):
        venv.reset(options={"reset_mask": np.array([True, False])})
    venv.reset(seed=0)
    before = venv.vehs.copy()
    bad_options = {"unknown option 'masks'": {"masks": np.array([True, False])},
                   "must be a mapping": [("sets", {})],
                   "noise_seed = 'seven'": {"noise_seed": "seven"},
                   "noise_seed = -1": {"noise_seed": -1},
                   "key 1 must be text": {"sets": {1: 2}},
                   "sets: must be a mapping": {"sets": "thrust_max=7"},
                   "not both": {"mask": np.ones(2, bool), "reset_mask": np.ones(2, bool)},
                   "bool ndarray of shape (2,), got list": {"reset_mask": [True, False]},
                   "got int64 array": {"reset_mask": np.array([1, 0])},
                   "got bool array of shape (3,)": {"reset_mask": np.ones(3, bool)},
                   "no slot is True": {"reset_mask": np.zeros(2, bool)}}
    for what, options in bad_options.items():
        with pytest.raises(ComshiftInputError) as exc:
            venv.reset(options=options)
        assert what in str(exc.value) and "\n" not in str(exc.value), (what, str(exc.value))
    for seed in ("1", [1], [1, "2"], 1.5, -1, [0, -1], "12"):
        with pytest.raises(ComshiftInputError, match="seed"):
            venv.reset(seed=seed)
    np.testing.assert_array_equal(venv.vehs, before)  # nothing was reset
    env = ComshiftEnv(**KW)
    for options in ({"reset_mask": np.ones(1, bool)}, {"noise_seed": 2.5}, "sets"):
        with pytest.raises(ComshiftInputError, match="options"):
            env.reset(options=options)


def test_unit_actions_map_onto_the_physical_box():
    """-1, 0, +1 of each entry are the box's low end, middle and high end, and the vehicle
    receives exactly what the physical interface would give it."""
    for scenario, action, kw in INTERFACES:
        task = core.make_task(scenario, action=action, **kw)
        lo, hi = task.action_low_high
        np.testing.assert_array_equal(core.to_physical(task, -np.ones(lo.size)), lo)
        np.testing.assert_array_equal(core.to_physical(task, np.ones(lo.size)), hi)
        np.testing.assert_allclose(core.to_physical(task, np.zeros(lo.size)), (lo + hi) / 2)
        np.testing.assert_allclose(core.from_physical(task, core.to_physical(
            task, np.linspace(-1, 1, lo.size))), np.linspace(-1, 1, lo.size), atol=1e-15)
    assert core.make_task("push_map").action_low_high[1][0] == 2.0  # dp up to 2 m
    unit = ComshiftEnv(**KW, record=False)
    phys = ComshiftEnv(**KW, action_scale="physical", record=False)
    for env in (unit, phys):
        env.reset(seed=4)
    assert phys.action_space.low[0] == -0.5 and unit.action_space.low[0] == -1.0
    for a in _actions(1, 5)[:, 0]:
        p = core.to_physical(unit.task, a.astype(float))
        got, want = unit.step(a), phys.step(p)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[4]["action_physical"], p)
        np.testing.assert_array_equal(want[4]["action_physical"], p)


def test_observations_stay_in_the_documented_box_when_the_vehicle_flips():
    env = ComshiftEnv("hover", "low", periods=25, record=False)
    assert env.observation_space.dtype == np.float32
    assert np.isfinite(env.observation_space.low).all()
    obs, _ = env.reset(seed=0)
    a = np.r_[np.ones(4), -np.ones(4), 0.0].astype(np.float32)  # half the rotors off
    clipped = False
    for _ in range(60):
        obs, _, te, tr, info = env.step(a)
        assert env.observation_space.contains(obs), obs
        clipped |= bool(np.any(obs == core.OBS_HIGH) | np.any(obs == core.OBS_LOW))
        if te or tr:
            break
    assert te and info["outcome"] in ("flipped", "diverged")
    assert clipped  # the state left the box: the observation was clipped into it
    i = 0
    for name, size in core.OBS_FIELDS:
        assert core.OBS_LOW[i:i + size].tolist() == [core.OBS_BOUNDS[name][0]] * size or \
            name == "tilt"
        i += size


@pytest.mark.parametrize(("scenario", "action", "kw"), INTERFACES)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(scenario, action, kw):
    env = ComshiftEnv(scenario, action, periods=10, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker",
                              reason="Stable-Baselines3 not installed (pip install "
                                     "'comshift[learn]')")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3.check_env(ComshiftEnv(scenario, action, periods=10, **kw), warn=True)


def test_sb3_vec_env_is_sb3s_dummy_vec_env_of_single_envs():
    """Step for step SB3's own DummyVecEnv over single envs: obs, rewards, dones,
    terminal_observation and TimeLimit.truncated (SB3's bootstrapping reads it)."""
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 not installed "
                                                    "(pip install 'comshift[learn]')")
    from stable_baselines3.common.vec_env import DummyVecEnv

    n, steps = 3, 30
    ours = comshift.envs.sb3_vec_env(n, **KW)
    ref = DummyVecEnv([lambda: ComshiftEnv(**KW, record=False) for _ in range(n)])
    assert ours.observation_space == ref.observation_space
    assert ours.action_space == ref.action_space
    ours.seed(9)
    ref.seed(9)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    kinds = set()
    for a in _actions(n, steps, seed=2):
        got, want = ours.step(a), ref.step(a)
        for x, y in zip(got[:3], want[:3], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        for i in np.flatnonzero(got[2]):
            g, w = got[3][i], want[3][i]
            np.testing.assert_array_equal(g["terminal_observation"], w["terminal_observation"])
            assert g["TimeLimit.truncated"] == w["TimeLimit.truncated"]
            assert g["outcome"] == w["terminal_info"]["outcome"] if "terminal_info" in w \
                else g["outcome"] != "running"
            kinds.add(g["TimeLimit.truncated"])
    assert kinds == {True, False}  # both truncations and terminations were compared
    assert ours.get_attr("render_mode") == [None] * n
    assert ours.env_is_wrapped(object) == [False] * n
    with pytest.raises(ComshiftInputError, match="SAME_STEP"):
        comshift.envs.sb3_vec_env(2, autoreset_mode=AutoresetMode.NEXT_STEP)


def test_ppo_runs_on_the_sb3_vec_env():
    sb3 = pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 not installed "
                                                          "(pip install 'comshift[learn]')")
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(comshift.envs.sb3_vec_env(4, **KW))
    model = sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0,
                    device="cpu")
    model.learn(128)
    assert model.num_timesteps == 128
    assert len(model.ep_info_buffer) >= 4  # VecMonitor saw the ends through our dones
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 2) and np.all(np.abs(action) <= 1.0)


# --- the hold reward ------------------------------------------------------------------------
def _pushing_row():
    """A vehicle row holding the paper's push (the schedule to 10 s: in contact, stuck)."""
    env = ComshiftEnv("push_map", "high", action_scale="physical", record=False)
    env.reset(seed=0)
    for _ in range(100):
        _, r, te, tr, info = env.step(env.scheduled_action().astype(np.float32))
    assert not (te or tr) and info["push_held"] and info["f_n"] > 5.0 and r > 0.0
    return env.task, env._veh.row.copy()


def test_hold_reward_pays_force_only_while_stuck_with_margin_and_level():
    """Each condition of the hold on its own removes the reward; ``force`` pays regardless."""
    task, row = _pushing_row()
    force_task = replace(task, reward="force")
    tr = slice(core.V.tr, core.V.tr + core.VN.tr)
    T = core.TRUTH.ix
    f_n = row[tr][T.f_n]
    n = row[core.V.act + core._A.n_W:core.V.act + core._A.n_W + 3]
    h = task.periods / 250.0
    no_end = np.array([False])
    r0 = core.reward(row[None], task, no_end)[0]
    assert r0 == pytest.approx(h * f_n / core.FORCE_SCALE_N)

    def broken(edit):
        r = row.copy()
        edit(r[tr])
        return r

    along = np.cross(n, [0.0, 0.0, 1.0])  # a direction in the wall's plane
    cases = {
        "slipping": lambda t: t.__setitem__(slice(T.v_WB_W, T.v_WB_W + 3),
                                            t[T.v_WB_W:T.v_WB_W + 3] + 0.05 * along),
        "leaning on friction": lambda t: t.__setitem__(
            slice(T.f_C_W, T.f_C_W + 3), f_n * n + 0.2 * f_n * np.array([0.0, 0.0, 1.0])),
        "rotor at its limit": lambda t: t.__setitem__(
            T.omega, 0.97 * np.sqrt(row[core.V.cc + core._C.lambda_max])),
        "pitched": lambda t: t.__setitem__(slice(T.R_WB, T.R_WB + 9), np.array(
            [[np.cos(0.25), 0, np.sin(0.25)], [0, 1, 0], [-np.sin(0.25), 0, np.cos(0.25)]]
        ).ravel()),
    }
    for what, edit in cases.items():
        r = broken(edit)
        assert not core.push_held(r[None])[0], what
        assert core.reward(r[None], task, no_end)[0] == 0.0, what
        assert core.reward(r[None], force_task, no_end)[0] > 0.0, what  # v1 pays it
    # just inside each limit it still pays
    ok = broken(lambda t: t.__setitem__(slice(T.v_WB_W, T.v_WB_W + 3),
                                        t[T.v_WB_W:T.v_WB_W + 3] + 0.01 * along))
    assert core.reward(ok[None], task, no_end)[0] > 0.0
    # no contact, no reward
    off = broken(lambda t: t.__setitem__(T.f_n, 0.0))
    assert not core.push_held(off[None])[0]


def test_a_termination_costs_an_episodes_worth_of_held_force():
    task, row = _pushing_row()
    end = np.array([True])
    lc = row[core.V.lc:core.V.lc + core.VN.lc]
    duration = lc[core.LC.n_ctrl] / lc[core.LC.rate]
    assert duration == pytest.approx(38.0)
    assert core.terminal_penalty(row[None], task)[0] == pytest.approx(
        duration * core.PENALTY_FORCE_N / core.FORCE_SCALE_N)
    assert core.reward(row[None], task, end)[0] < -100.0
    assert core.terminal_penalty(row[None], replace(task, reward="force"))[0] == \
        core.TERMINAL_PENALTY
    assert gym.spec("comshift/Push-v2").kwargs["reward"] == "hold"
    assert gym.spec("comshift/Push-v1").kwargs["reward"] == "force"
    with pytest.raises(ComshiftInputError, match="reward"):
        ComshiftEnv(reward="forces")


def test_pushing_the_rotors_to_their_limit_no_longer_pays():
    """The loophole: the deepest push (dp = 2 m) holds the most force on the reference plant
    with the rotors at ~98 % of their speed limit. ``force`` ranks it first; ``hold`` pays it
    only while the rotors keep margin and ranks a push with margin above it."""
    def episode(dp, reward):
        env = ComshiftEnv("push_map", "high", action_scale="physical", reward=reward,
                          record=False)
        env.reset(seed=0)
        ret, held, t = 0.0, 0, 0.0
        while True:
            a = env.scheduled_action() if t < 8.0 else np.array([dp, 0.18])
            _, r, te, tr, info = env.step(a.astype(np.float32))
            ret, held, t = ret + r, held + info["push_held"], info["t"]
            if te or tr:
                return ret, held, info["outcome"]

    deep_f, _, out = episode(2.0, "force")
    margin_f, _, _ = episode(1.6, "force")
    deep_h, deep_held, _ = episode(2.0, "hold")
    margin_h, margin_held, _ = episode(1.6, "hold")
    assert out == "complete" and deep_f > margin_f  # the old reward's favourite
    assert margin_h > deep_h and deep_held < 0.2 * margin_held


# --- the examples: training, evaluation ----------------------------------------------------
def _example(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_evaluate_learned_fixed_plates_scale_the_schedule_and_pair_the_draws():
    """The ``paper`` policy is the scenario's schedule; ``best_fixed``'s hold depth scales the
    ramp from the contact depth 0.4 m; its plate replaces the schedule's; slots seeded alike
    meet the same draw (the paired comparison)."""
    ex = _example("evaluate_learned")
    env = ComshiftVectorEnv(4, "push_map", "high", draws=ex.DRAWS)
    env.reset(seed=[3, 3, 3, 4])
    dp, pl = np.array([1.2, 2.0, 1.2, 1.2]), np.array([0.18, 0.18, 0.06, 0.18])
    rets, deep = np.zeros(4), 0
    for _ in range(400):
        sched = core.to_physical(env.task, env.scheduled_actions())
        a = ex.fixed_actions(env, dp, pl)
        phys = core.to_physical(env.task, a)
        np.testing.assert_allclose(phys[0], sched[0], atol=1e-5)  # paper = the schedule
        d = sched[1, 0]
        want = 0.4 + 2.0 * (d - 0.4) if d > 0.4 else d  # (2.0 - 0.4) / (1.2 - 0.4) = 2
        assert phys[1, 0] == pytest.approx(want, abs=1e-5)
        deep += d > 0.5
        assert phys[2, 1] == pytest.approx(0.06 if sched[2, 1] > 0 else 0.0, abs=1e-6)
        _, r, te, tr, _ = env.step(a)
        rets += r
        if (te | tr).any():
            break
    assert deep > 0  # the ramp was reached
    assert rets[0] != rets[3]  # another seed, another draw
    res = ex.rollout(ComshiftVectorEnv(3, "push_map", "high", draws=ex.DRAWS), [5, 5, 6],
                     lambda e, o: ex.fixed_actions(e, np.full(3, 1.2), np.full(3, 0.18)))
    assert res["return"][0] == res["return"][1] != res["return"][2]
    assert res["outcome"][0] == res["outcome"][1] != "running"


def test_train_ppo_runs_and_scores_the_schedule_as_single_envs_do(tmp_path):
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 not installed "
                                                    "(pip install 'comshift[learn]')")
    import json

    ex = _example("train_ppo")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tiny rollout truncates SB3's mini-batch
        assert ex.main(["--n-envs", "2", "--steps", "256", "--eval-episodes", "2",
                        "--out", str(tmp_path), "--figure", str(tmp_path / "f.png")]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["env_steps"] == 256 and (tmp_path / "model.zip").exists()
    assert (tmp_path / "f.png").stat().st_size > 1000
    # the schedule's held-out score, episode by episode on single environments
    want = []
    for seed in (10_000, 10_001):
        env = ComshiftEnv("push_map", "high", draws=ex.DRAWS, record=False)
        env.reset(seed=seed)
        ret, end = 0.0, False
        while not end:
            _, r, te, tr, _ = env.step(env.scheduled_action().astype(np.float32))
            ret, end = ret + r, te or tr
        want.append(ret)
    assert s["eval_scheduled"]["mean"] == pytest.approx(np.mean(want), abs=1e-3)
    assert s["eval_scheduled"]["sem"] == pytest.approx(np.std(want, ddof=1) / np.sqrt(2),
                                                       abs=1e-3)


def test_cleanrl_ppo_runs_and_its_saved_agent_scores_as_reported(tmp_path):
    torch = pytest.importorskip("torch", reason="PyTorch not installed "
                                               "(pip install 'comshift[learn]')")
    import json

    ex = _example("cleanrl_ppo")
    assert ex.main(["--n-envs", "2", "--rollout", "8", "--steps", "32", "--eval-episodes", "2",
                    "--out", str(tmp_path), "--figure", str(tmp_path / "f.png")]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["env_steps"] == 32
    agent = ex.Agent(core.OBS_SIZE, 2)
    agent.load_state_dict(torch.load(tmp_path / "agent.pt"))
    assert ex.held_out_return(agent, 2, s["eval_seed0"]) == s["eval_after"]
    assert s["eval_after"] != s["eval_before"]  # the update moved the policy
