"""The Gymnasium environments: API conformance, determinism, equality with simulate and fleets."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import comshift  # noqa: E402
from comshift.control.law import CONFIG  # noqa: E402
from comshift.envs import core  # noqa: E402
from comshift.envs.single import ComshiftEnv  # noqa: E402
from comshift.envs.vector import ComshiftVectorEnv  # noqa: E402
from comshift.errors import ComshiftInputError  # noqa: E402
from comshift.scenarios import load_scenario  # noqa: E402
from comshift.sim import loop as lp  # noqa: E402

#: push_map shortened: 2 s of plate travel (to 0.02 m at 10 mm/s) and 2 s of hold.
SHORT = {"phases.plate.duration_s": 2.0, "phases.plate.settle_s": 1.0,
         "phases.plate.plate_target_m": 0.02, "phases.hold.duration_s": 2.0,
         "phases.hold.settle_s": 1.0}
#: The robustness study's randomisation (studies/push_map_robust.yaml).
ROBUST = ("friction=uniform:0.2:0.8", "thrust_max=uniform:6:12", "latency=uniform:0.005:0.04")


def test_registered_ids_make_both_envs():
    for env_id in ("comshift/Push-v2", "comshift/Hover-v2"):
        env = gym.make(env_id, action="residual", periods=5)
        obs, info = env.reset(seed=0)
        assert obs.shape == (core.OBS_SIZE,) and obs.dtype == np.float32
        assert info["outcome"] == "running"
        env.close()
        spec = gym.spec(env_id)  # the defaults are stated in the spec
        assert spec.kwargs["engine"] == "reference" and spec.kwargs["periods"] == 25
        assert spec.kwargs["action_scale"] == "unit"
    assert gym.make("comshift/Push-v2").unwrapped.task.pushing
    assert not gym.make("comshift/Hover-v2").unwrapped.task.pushing
    # v1, the definition before, acts in the physical box
    assert gym.make("comshift/Push-v1").unwrapped.task.action_scale == "physical"


@pytest.mark.parametrize("scenario", ["push_map", "hover"])
@pytest.mark.parametrize("action", core.ACTIONS)
def test_check_env_passes(scenario, action):
    env = ComshiftEnv(scenario, action, periods=10, draws=ROBUST[:1] if scenario == "push_map"
                      else ())
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("scenario", ["push_map", "hover"])
def test_check_env_passes_for_the_wrench_residual(scenario):
    env = ComshiftEnv(scenario, "residual", residual="wrench", periods=10)
    assert env.action_space.shape == (5,)
    check_env(env, skip_render_check=True)


def test_check_env_passes_on_mujoco():
    check_env(ComshiftEnv("push_map", "high", engine="mujoco", periods=10),
              skip_render_check=True)


def test_bad_keywords_are_input_errors():
    for kw in ({"action": "mid"}, {"engine": "bullet"}, {"periods": 0},
               {"draws": ["friction=uniform:0.8:0.2"]}, {"draws": ["nope=uniform:0:1"]},
               {"sets": {"thrust_max": -1.0}}, {"action": "residual", "residual": "torque"},
               {"residual_force_n": -1.0}, {"residual_torque_nm": float("inf")}):
        with pytest.raises(ComshiftInputError):
            ComshiftEnv("push_map", **kw)
    with pytest.raises(ComshiftInputError):
        ComshiftVectorEnv(0)



def test_bad_actions_are_one_line_input_errors_naming_the_space():
    """A wrong shape, a non-finite entry or a non-number is refused before the vehicle moves,
    with one line naming the expected shape and the box (not NumPy's reshape message)."""
    env = ComshiftEnv("push_map", "high", sets=SHORT, periods=5, record=False)
    ref = ComshiftEnv("push_map", "high", sets=SHORT, periods=5, record=False)
    env.reset(seed=3)
    ref.reset(seed=3)
    good = np.array([0.2, 0.05])
    bad = {"got shape (3,)": np.zeros(3), "got shape ()": 0.1,
           "got shape (1, 2)": good[None, :], "got nan at index 0": np.array([np.nan, 0.05]),
           "got inf at index 1": np.array([0.2, np.inf]),
           "got list that is not numeric": ["deep", "plate"]}
    for what, action in bad.items():
        msg = _message(env, action)
        assert "\n" not in msg and msg.endswith(what), msg
        assert msg.startswith(
            "ComshiftEnv.step(action): expected shape (2,) of finite numbers, the high action "
            "in [-1, 1] for [dp_m in [-0.5, 2], plate_target_m in [0, 0.18]]"), msg
    for _ in range(3):  # the refused actions left the episode as it was
        np.testing.assert_array_equal(env.step(good)[0], ref.step(good)[0])
    hover = ComshiftEnv("hover", "residual", residual="wrench", periods=5, record=False)
    hover.reset(seed=0)
    msg = _message(hover, np.zeros(4))
    assert "expected shape (5,)" in msg and "F_x" in msg and "Gamma_z" in msg

    n = 3
    venv = ComshiftVectorEnv(n, "hover", "high", periods=5)
    venv.reset(seed=0)
    before = venv.vehs.copy()
    for action in (np.zeros(n), np.zeros((n + 1, 1)), np.zeros(1)):
        with pytest.raises(ComshiftInputError, match=r"expected shape \(3, 1\)"):
            venv.step(action)
    actions = np.full((n, 1), 0.05)
    actions[2, 0] = np.nan
    with pytest.raises(ComshiftInputError, match=r"per vehicle; got nan at index \(2, 0\)$"):
        venv.step(actions)
    np.testing.assert_array_equal(venv.vehs, before)


def _message(env, action):
    with pytest.raises(ComshiftInputError) as exc:
        env.step(action)
    return str(exc.value)


def _episode(env, seed, n_steps):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n_steps):
        obs, r, te, tr, info = env.step(env.action_space.sample())
        out.append(np.r_[obs.astype(float), r, te, tr])
        if te or tr:
            break
    return np.concatenate(out), info


def test_same_seed_same_episode_other_seed_other_draws():
    env = ComshiftEnv("push_map", "residual", sets=SHORT, draws=ROBUST, periods=50)
    a, ia = _episode(env, 7, 40)
    b, ib = _episode(env, 7, 40)
    c, ic = _episode(env, 8, 40)
    assert np.array_equal(a, b) and ia["draws"] == ib["draws"]
    assert ia["draws"] != ic["draws"] and not np.array_equal(a[:100], c[:100])
    lo_hi = {"friction": (0.2, 0.8), "thrust_max": (6, 12), "latency": (0.005, 0.04)}
    for k, (lo, hi) in lo_hi.items():
        assert lo <= ia["draws"][k] <= hi


def _simulate_log(scenario, sets):
    setup = comshift.resolve(load_scenario(scenario), sets=sets, engine="reference")
    return comshift.run(setup, observer=False).log


def _assert_logs_equal(got, want):
    assert len(got) == len(want) and list(got.columns) == list(want.columns)
    for col in want.columns:  # every column: truth, estimate, set point, command, diagnostics
        np.testing.assert_allclose(got[col].to_numpy(float), want[col].to_numpy(float), rtol=0,
                                   atol=1e-9, err_msg=col)


def test_high_interface_with_the_schedule_reproduces_simulate():
    env = ComshiftEnv("push_map", "high", periods=1)
    seed = env.task.scenario.seed
    env.reset(seed=0, options={"noise_seed": seed})
    done = False
    steps = 0
    while not done:
        _, _, te, tr, info = env.step(env.scheduled_action())
        done = te or tr
        steps += 1
    assert tr and info["outcome"] == "complete"
    assert steps == round(env.task.scenario.duration_s * 250)
    _assert_logs_equal(env.log(), _simulate_log("push_map", {}))


@pytest.mark.parametrize("residual", core.RESIDUALS)
def test_zero_residual_reproduces_simulate_at_any_step_length(residual):
    env = ComshiftEnv("push_map", "residual", periods=37, sets=SHORT, residual=residual)
    env.reset(seed=0, options={"noise_seed": env.task.scenario.seed})
    while True:
        _, _, te, tr, _ = env.step(np.zeros(env.action_space.shape))
        if te or tr:
            break
    _assert_logs_equal(env.log(), _simulate_log("push_map", SHORT))


def test_high_push_depth_sets_the_steady_force():
    """In steady contact the impedance gives f_n = K_x dp (friction acts along the wall)."""
    k_x = None
    forces = {}
    for dp in (0.3, 0.5):
        env = ComshiftEnv("push_map", "high", sets=SHORT, periods=25, action_scale="physical")
        env.reset(seed=1)
        k_x = float(env.unwrapped._veh.part("cc", CONFIG.size)[CONFIG.ix.K_p])
        f = []
        while True:
            sched = env.scheduled_action()
            t = env.unwrapped._veh.row[lp.V.ls + lp.LS.k] / 250.0
            a = np.array([dp if t >= 8.0 else sched[0], sched[1]])
            _, _, te, tr, info = env.step(a)
            if info["t"] > 10.0:
                f.append(info["f_n"])
            if te or tr:
                break
        assert not te
        forces[dp] = np.mean(f[-5:])
    for dp, f in forces.items():
        assert f == pytest.approx(k_x * dp, rel=0.03)


def _k_step(env):
    return env.unwrapped._veh.row[lp.V.ls + lp.LS.k] / 250.0


def test_wrench_residual_body_x_force_adds_to_the_wall_force():
    """A body-x force residual dF in steady contact: the impedance holds K_n (dp - delta) with
    the foam's delta = f_n / k, so f_n = (K_n dp + dF) / (1 + K_n / k) and the wall force moves
    by dF k / (k + K_n). The wall is turned 30 deg (the vehicle faces it): a residual applied
    along x_W instead of x_B would give cos 30 of it, one of the wrong sign its negative."""
    from comshift.sim.setup import contact_params

    sets = {**SHORT, "dp": 0.4, "wall.yaw_deg": 30.0, "initial.rpy_deg": [0.0, 0.0, 30.0]}
    force = {}
    for a0 in (-1.0, 1.0):
        env = ComshiftEnv("push_map", "residual", residual="wrench", sets=sets, periods=250,
                          residual_force_n=2.0)
        env.reset(seed=1)
        f = []
        while True:  # the residual once in contact (t >= 8 s): F_x = 2 a0 N
            a = np.array([a0 if _k_step(env) >= 8.0 else 0.0, 0.0, 0.0, 0.0, 0.0])
            _, _, te, tr, info = env.step(a)
            f.append(info["f_n"])
            if te or tr:
                break
        assert tr and info["outcome"] == "complete"
        force[a0] = np.mean(f[-2:])
        act = env.unwrapped._veh.part("act", core.ACTION.size)
        np.testing.assert_array_equal(act[core._A.dwrench_B:core._A.dwrench_B + 6],
                                      [2.0 * a0, 0, 0, 0, 0, 0])
    veh = env.unwrapped._veh
    n_W = veh.part("act", core.ACTION.size)[core._A.n_W:core._A.n_W + 3]
    k_n = float(n_W**2 @ veh.part("cc", CONFIG.size)[CONFIG.ix.K_p:CONFIG.ix.K_p + 3])
    k = contact_params(veh.setup).contact.stiffness_n_m
    assert force[1.0] - force[-1.0] == pytest.approx(4.0 * k / (k + k_n), rel=0.01)


def _hold_action(env, action):
    """Step ``env`` with one constant action to the episode's end: (truncated, last info)."""
    while True:
        _, _, te, tr, info = env.step(action)
        if te or tr:
            return tr, info


def test_wrench_residual_body_z_force_lifts_the_hover_by_df_over_k():
    """In INTERACTION (no position integral) a body-z force residual dF is held by the
    impedance alone: K_z e_z = dF, the hover moves up by dF / K_z (down for -dF)."""
    sets = {"phases.hover_nav.duration_s": 1.0, "phases.hover_int.duration_s": 5.0}
    for a1 in (-1.0, 1.0):
        env = ComshiftEnv("hover", "residual", residual="wrench", sets=sets, periods=250,
                          residual_force_n=2.0)
        env.reset(seed=1)
        tr, info = _hold_action(env, np.array([0.0, a1, 0.0, 0.0, 0.0]))
        assert tr and info["outcome"] == "complete"
        cc = env.unwrapped._veh.part("cc", CONFIG.size)
        k_z = cc[CONFIG.ix.K_p + 2]
        # the commanded thrust, the law's plus dF, still carries the weight
        f_z = env.log().F_des_B_z_N.to_numpy()[-250:].mean()
        assert f_z == pytest.approx(cc[CONFIG.ix.m] * cc[CONFIG.ix.g], abs=0.05)
        assert info["p_WB"][2] - 1.0 == pytest.approx(2.0 * a1 / k_z, abs=1.5e-3)


def test_wrench_residual_roll_torque_tilts_and_shifts_the_hover():
    """The roll channel has no integral (K_I,x = 0): a torque residual dG about x_B is held by
    K_R,x e_R,x = dG. The thrust then leans by that angle unless the set point's roll leans
    back, which the impedance asks for at K_y e_y = -m g sin(e_R,x): the vehicle hovers level,
    displaced along -y_W for a positive dG (a torque about y_B or z_B would do neither)."""
    sets = {"phases.hover_nav.duration_s": 1.0, "phases.hover_int.duration_s": 6.0}
    for a2 in (-1.0, 1.0):
        env = ComshiftEnv("hover", "residual", residual="wrench", sets=sets, periods=250,
                          residual_torque_nm=0.2)
        env.reset(seed=1)
        tr, info = _hold_action(env, np.array([0.0, 0.0, a2, 0.0, 0.0]))
        assert tr and info["outcome"] == "complete"
        cc = env.unwrapped._veh.part("cc", CONFIG.size)
        ix = CONFIG.ix
        e_r = 0.2 * a2 / cc[ix.K_R]
        log = env.log()
        assert log.e_R_x_rad.to_numpy()[-250:].mean() == pytest.approx(e_r, rel=0.03)
        assert abs(log.e_R_y_rad.to_numpy()[-250:].mean()) < 0.1 * abs(e_r)
        e_y = -cc[ix.m] * cc[ix.g] * np.sin(e_r) / cc[ix.K_p + 1]
        assert info["p_WB"][1] == pytest.approx(e_y, rel=0.05)


def test_low_interface_bypasses_the_controller():
    env = ComshiftEnv("hover", "low", periods=5)  # unit actions: u = (a + 1) / 2 for rotors
    env.reset(seed=0)
    u = np.array([0.5, 0.6, 0.7, 0.55, 0.65, 0.45, 0.5, 0.6, 0.5])
    env.step(np.r_[2.0 * u[:8] - 1.0, u[8]])
    log = env.log()
    cc = env.unwrapped._veh.part("cc", CONFIG.size)
    w_max = np.sqrt(cc[CONFIG.ix.lambda_max])
    a_min, a_max = cc[CONFIG.ix.a_min], cc[CONFIG.ix.a_max]
    for i in range(8):
        np.testing.assert_allclose(log[f"omega_cmd_{i + 1}_rad_s"], u[i] * w_max, rtol=1e-14)
    np.testing.assert_allclose(log["tilt_cmd_rad"], a_min + 0.75 * (a_max - a_min), rtol=1e-14)


def test_high_plate_target_moves_the_plate():
    end = {}
    for goal in (None, 0.1):
        env = ComshiftEnv("push_map", "high", sets=SHORT, periods=250, action_scale="physical")
        env.reset(seed=0)
        while True:
            a = env.scheduled_action()
            _, _, te, tr, info = env.step(np.array([a[0], a[1] if goal is None else goal]))
            if te or tr:
                break
        end[goal] = info["plate_l"]
    assert end[None] == pytest.approx(0.02, abs=2e-3)  # the schedule's target
    assert end[0.1] > end[None] + 1e-3  # further, within the rate limit


def _single_run(seed, kw, actions, n_env_steps):
    """One single env driven as a NEXT_STEP autoreset vector slot."""
    env = ComshiftEnv(**kw, record=False)
    obs, _ = env.reset(seed=seed)
    rows, done = [np.r_[obs.astype(float), 0.0, 0.0, 0.0]], False
    for a in actions[:n_env_steps]:
        if done:
            obs, _ = env.reset()
            rows.append(np.r_[obs.astype(float), 0.0, 0.0, 0.0])
            done = False
            continue
        obs, r, te, tr, _ = env.step(a)
        rows.append(np.r_[obs.astype(float), r, te, tr])
        done = te or tr
    return rows


@pytest.mark.parametrize("draws", [ROBUST, ()])
def test_vector_env_equals_single_envs_step_for_step(draws):
    """With draws every episode is resolved and packed; without, the vector env copies one
    packed row into every slot (first reset and autoresets) and the single env copies it too."""
    kw = {"scenario": "push_map", "action": "high", "action_scale": "physical", "sets": SHORT,
          "draws": draws,
          "periods": 250}
    n, steps = 3, 40
    venv = ComshiftVectorEnv(n, **kw)
    rng = np.random.default_rng(5)
    lo, hi = venv.task.action_low_high
    actions = rng.uniform(lo, hi, (steps, n, lo.size))
    actions[:, :, 0] = rng.uniform(0.0, 1.4, (steps, n))  # some pushes saturate, some hold
    obs, _ = venv.reset(seed=11)
    got = [[np.r_[o.astype(float), 0.0, 0.0, 0.0]] for o in obs]
    resets = 0
    for k in range(steps):
        obs, r, te, tr, _ = venv.step(actions[k])
        resets += int((te | tr).sum())
        for i in range(n):
            got[i].append(np.r_[obs[i].astype(float), r[i], te[i], tr[i]])
    assert resets >= n  # every slot ended an episode at least once
    for i in range(n):
        want = _single_run(11 + i, kw, actions[:, i], steps)
        np.testing.assert_array_equal(np.array(got[i]), np.array(want))


_RENDER = """
import sys
import numpy as np
from comshift.envs.single import ComshiftEnv
scenario, engine = sys.argv[1], sys.argv[2]
env = ComshiftEnv(scenario, "residual", engine=engine, render_mode="rgb_array", periods=50)
env.reset(seed=0)
env.step(np.zeros(4))
frame = env.render()
assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
# the side camera centres the vehicle: the middle of the frame differs from the corners
mid = frame[80:160, 100:220].astype(float).mean(axis=(0, 1))
corner = frame[:40, :40].astype(float).mean(axis=(0, 1))
assert np.abs(mid - corner).max() > 5.0, (mid, corner)
env.close()
print("ok")
"""


@pytest.mark.parametrize(("scenario", "engine"), [("hover", "reference"),
                                                 ("push_map", "reference"),
                                                 ("push_map", "mujoco")])
def test_render_gives_an_rgb_frame_of_the_video_camera(scenario, engine):
    import os
    import subprocess
    import sys

    from conftest import gl_backend

    backend = gl_backend()  # the GL backend is chosen once per process: render in a new one
    if backend is None:
        pytest.skip("no OpenGL for offscreen rendering (MUJOCO_GL=egl or osmesa)")
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    r = subprocess.run([sys.executable, "-c", _RENDER, scenario, engine], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_packed_vehicle_reuse_equals_a_fresh_pack():
    """Episodes without draws copy one packed vehicle: the same row as resolve + pack."""
    from comshift.sim.run import pack_vehicle

    task = core.make_task("push_map", sets=SHORT)
    rng = np.random.default_rng(3)
    for _ in range(2):
        veh, draws = core.new_vehicle(task, rng)
        fresh = pack_vehicle(comshift.resolve(task.scenario, sets=SHORT, engine="reference",
                                              seed=draws["noise_seed"]), record=False)
        same = np.ones(veh.row.size, bool)  # the env writes the action and first set point
        for block in ("act", "ref"):
            same[lp.VEHICLE.slice(block)] = False
        assert np.array_equal(veh.row[same], fresh.row[same])
        assert veh.rng.standard_normal() == fresh.rng.standard_normal()


def test_make_vec_uses_the_compiled_vector_env():
    venv = gym.make_vec("comshift/Push-v2", num_envs=4, vectorization_mode="vector_entry_point",
                        action="residual", sets=SHORT, periods=100)
    assert isinstance(venv.unwrapped, ComshiftVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, core.OBS_SIZE)
    obs, r, _, _, info = venv.step(np.zeros((4, 4)))
    assert obs.shape == (4, core.OBS_SIZE) and r.shape == (4,) and info["f_n"].shape == (4,)


def test_draws_reach_one_copy_for_model_error():
    """A controller-only draw changes the controller's mass, not the plant's (model error)."""
    # from 3.2 kg: below about 3.12 kg the controller copy's derived plate range
    # (params/derive.py, 0.375 (m / m_S) L) falls under push_map's 0.18 m plate goal
    task = core.make_task("push_map", draws=["controller.mass.total_kg=uniform:3.2:3.6"])
    rng = np.random.default_rng(0)
    masses = set()
    for _ in range(3):
        veh, draws = core.new_vehicle(task, rng)
        m_ctrl = veh.part("cc", CONFIG.size)[CONFIG.ix.m]
        assert m_ctrl == pytest.approx(draws["controller.mass.total_kg"], rel=1e-12)
        assert veh.setup.plant_params.mass.total_kg != m_ctrl
        masses.add(m_ctrl)
    assert len(masses) == 3


def test_example_largest_push_follows_the_static_envelope():
    """The worked example's score of a fixed plate lies just below the analytic push envelope
    of the same 7 N platform (an independent computation: an LP over rotor thrusts and tilt)."""
    import importlib.util
    from pathlib import Path

    from comshift.analysis.envelope import push_envelope

    path = Path(__file__).parents[1] / "examples" / "learn_plate_schedule.py"
    spec = importlib.util.spec_from_file_location("learn_plate_schedule", path)
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    plates = np.array([0.0, 0.18])
    res = ex.evaluate(np.repeat(plates[:, None], 4, axis=1), [5000])
    params = comshift.resolve(load_scenario("push_map"), sets={"thrust_max": 7.0}).plant_params
    env = push_envelope(params, plate_l_m=plates, thrust_max_n=7.0)
    f_env = np.array([p.f_max_n for p in env.points])
    got = res["largest_push_N"][:, 0]
    assert np.all(got < f_env + 0.3) and np.all(got > f_env - 1.5), (got, f_env)
    assert got[1] - got[0] > 2.0  # moving the CoM forward raises the largest push
    assert all(o == "saturated" for o in res["outcome"][:, 0])
