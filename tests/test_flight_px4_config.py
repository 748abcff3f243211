"""``comshift px4-config``: PX4's parameters for this vehicle (comshift.flight.px4_config).

The geometry tests rebuild PX4's effectiveness matrix here, from the written ``.params`` file and
PX4's formula (thrust = CT a, moment = CT r x a - CT KM a about the CoM, FRD; a tilted axis
(sin t, 0, -cos t) towards front), independently of the module's own :func:`effectiveness`, and
compare it with comshift's analytic wrench map (``comshift.model.wrench.wrench_map``) converted
FLU -> FRD in the test. A sign or frame slip in the written values fails them (the mutation test
shows each one does).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import yaml

from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.flight import px4_config as pc
from comshift.flight.config import FlightConfig, motor_controls, servo_controls
from comshift.flight.supervisor import SupervisorConfig
from comshift.model.wrench import BACK, wrench_map
from comshift.params import load_params

#: A platform that exercises every term: unequal coaxial pairs, rotor and CoM heights.
ODD_PLATFORM = {"rotor.coaxial_efficiency": 0.8, "aero.pair_efficiency": [1.0, 0.95, 0.85, 0.9],
                "aero.pair_drag_factor": [1.1, 1.0, 0.9, 1.2], "vertical.com_z_m": -0.06,
                "vertical.rotor_front_z_m": 0.02, "vertical.rotor_back_z_m": 0.035}
#: A motor map that is not the identity, an asymmetric servo range.
ODD_CONFIG = {"motors": {"index": [3, 0, 7, 1, 5, 2, 6, 4]},
              "servo": {"index": 0, "tilt_min_deg": -30.0, "tilt_max_deg": 90.0}}


def written(tmp_path, args=()):
    """Run the command into tmp_path/out; the parsed .params file {name: (value, type)}."""
    out = tmp_path / "out"
    assert main(["px4-config", "--out", str(out), *args]) == 0
    return pc.parse_params_file((out / "comshift.params").read_text())


def config_file(tmp_path, data):
    path = tmp_path / "flight.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def params_file(tmp_path, overrides):
    path = tmp_path / "platform.yaml"
    nested: dict = {}
    for key, value in overrides.items():
        *head, last = key.split(".")
        d = nested
        for h in head:
            d = d.setdefault(h, {})
        d[last] = value
    path.write_text(yaml.safe_dump(nested))
    return str(path)


# ---------------------------------------------------------------- PX4's side, built in the test
def px4_effectiveness(v, servo_u):
    """PX4's effectiveness (6, n) [moment; thrust], FRD, from parameter values (test's own)."""
    n = int(v["CA_ROTOR_COUNT"])
    E = np.zeros((6, n))
    lo, hi = math.radians(v["CA_SV_TL0_MINA"]), math.radians(v["CA_SV_TL0_MAXA"])
    assert v["CA_SV_TL0_TD"] == 0  # towards front: the axis turns in the x-z plane
    t = lo + (servo_u + 1.0) / 2.0 * (hi - lo)
    for k in range(n):
        ct, km = v[f"CA_ROTOR{k}_CT"], v[f"CA_ROTOR{k}_KM"]
        r = np.array([v[f"CA_ROTOR{k}_PX"], v[f"CA_ROTOR{k}_PY"], v[f"CA_ROTOR{k}_PZ"]])
        if v[f"CA_ROTOR{k}_TILT"] == 1:
            a = np.array([math.sin(t), 0.0, -math.cos(t)])
        else:
            a = np.array([v[f"CA_ROTOR{k}_AX"], v[f"CA_ROTOR{k}_AY"], v[f"CA_ROTOR{k}_AZ"]])
            a = a / np.linalg.norm(a)
        E[:3, k] = ct * np.cross(r, a) - ct * km * a
        E[3:, k] = ct * a
    return E


def comshift_wrench_frd(params, tilt, lam, plate_m=0.0):
    """comshift's wrench H(a) lambda as [moment about the CoM; force] in FRD (the test's own)."""
    w = wrench_map(tilt, params, vertical=True) @ lam  # [F; Gamma about O_B], FLU
    F, G = w[:3], w[3:]
    c = np.array([params.com_ratio * plate_m, 0.0, params.vertical.com_z_m])
    G = G - np.cross(c, F)
    flip = np.array([1.0, -1.0, -1.0])  # FLU -> FRD: y and z change sign
    return np.concatenate([flip * G, flip * F])


def motor_commands(params, cfg, lam):
    """ActuatorMotors.control (12,) comshift sends for lambda = Omega^2 (normalised thrust)."""
    from comshift.model.aero import thrust_coefficients

    k_t = thrust_coefficients(params)
    out = np.zeros(12)
    motor_controls(np.sqrt(lam), k_t, k_t * params.rotor.omega_max_rad_s**2, cfg.motors, out)
    return out


def check_geometry(values, params, cfg, plate_m, tilts_deg=(0.0, 30.0, -25.0, 80.0)):
    """Largest error of PX4's wrench against comshift's over tilts and random rotor speeds."""
    rng = np.random.default_rng(3)
    servo = np.zeros(8)
    err = 0.0
    for deg in tilts_deg:
        tilt = math.radians(deg)
        servo_controls(tilt, cfg.servo, servo)
        E = px4_effectiveness(values, float(servo[cfg.servo.index]))
        for _ in range(4):
            lam = rng.uniform(0.1, 0.9, 8) * params.rotor.omega_max_rad_s**2
            n = motor_commands(params, cfg, lam)[: E.shape[1]]
            px4 = E @ np.nan_to_num(n)
            ref = comshift_wrench_frd(params, tilt, lam, plate_m)
            err = max(err, float(np.max(np.abs(px4 - ref)) / np.max(np.abs(ref))))
    return err


# -------------------------------------------------------------------------------- the tests
def test_every_written_name_is_a_pinned_px4_parameter(tmp_path):
    pinned = pc.pinned()
    src = pc.pinned_file()["sources"]
    cases = [(), ("--config", config_file(tmp_path, ODD_CONFIG), "--output-bank", "PWM_AUX",
                  "--servo-channel", "12", "--force")]
    for args in cases:
        got = written(tmp_path, args)
        for name, (value, typ) in got.items():
            spec = pinned[name]  # KeyError: a name not verified against PX4's definitions
            assert typ == pc.MAV_PARAM_TYPE[spec.type], name
            spec.check(value, "test")
            assert re.fullmatch(r"[0-9a-f]{40}", src[spec.source]["commit"])
            assert src[spec.source]["path"].startswith("src/")
    # PX4's parameter names are at most 16 characters
    assert max(len(n) for n in pinned) <= 16


def test_the_rc_script_sets_the_same_values(tmp_path):
    got = written(tmp_path)
    lines = (tmp_path / "out" / "comshift.rc").read_text().splitlines()
    sets = [ln.split() for ln in lines if ln.startswith("param set-default ")]
    assert {s[2]: float(s[3]) for s in sets} == {k: v for k, (v, _) in got.items()}
    assert all(ln.startswith("#") or ln.startswith("param set-default ") or not ln.strip()
               for ln in lines)  # NuttX's shell: comments on lines of their own


def test_rotor_positions_closed_form(tmp_path):
    """Rotor 1 at (+L, -W) in FLU is at (+L, +W) in FRD: y and z flip; KM's sign by spin."""
    params = load_params()
    L, W = params.geometry.arm_x_m, params.geometry.arm_y_m
    v = {k: val for k, (val, _) in written(tmp_path).items()}
    flu = {1: (L, -W), 2: (L, W), 3: (-L, W), 4: (-L, -W), 5: (-L, -W), 6: (L, -W), 7: (L, W),
           8: (-L, W)}
    kb_kt = params.rotor.k_b / params.rotor.k_t
    for i, (x, y) in flu.items():
        k = i - 1  # identity motor map
        assert v[f"CA_ROTOR{k}_PX"] == pytest.approx(x)
        assert v[f"CA_ROTOR{k}_PY"] == pytest.approx(-y)
        assert v[f"CA_ROTOR{k}_PZ"] == pytest.approx(0.0, abs=1e-12)
        # drag torque (-1)^i k_b Omega^2 along z_B: odd i turn CCW seen from above -> KM > 0
        assert v[f"CA_ROTOR{k}_KM"] == pytest.approx((1 if i % 2 else -1) * kb_kt)
        assert v[f"CA_ROTOR{k}_CT"] == pytest.approx(params.thrust_max_n)
        assert v[f"CA_ROTOR{k}_TILT"] == (1 if k in BACK else 0)
    assert v["CA_AIRFRAME"] == 8 and v["CA_ROTOR_COUNT"] == 8 and v["CA_SV_TL_COUNT"] == 1
    # yaw-balanced: the KM of each coaxial pair cancel
    for a, b in ((0, 5), (1, 6), (2, 7), (3, 4)):
        assert v[f"CA_ROTOR{a}_KM"] == -v[f"CA_ROTOR{b}_KM"]


def test_px4_effectiveness_reproduces_comshifts_wrench_map(tmp_path):
    """PX4's matrix from the .params file = comshift's H(a) at tilt 0 and tilted, FRD."""
    assert check_geometry({k: v for k, (v, _) in written(tmp_path).items()}, load_params(),
                          FlightConfig(), 0.0) < 1e-6
    # every term: coaxial pairs, heights, the CoM moved by the plate, a permuted motor map,
    # an asymmetric servo range
    pf, cf = params_file(tmp_path, ODD_PLATFORM), config_file(tmp_path, ODD_CONFIG)
    v = {k: val for k, (val, _) in written(
        tmp_path, ("--params", pf, "--config", cf, "--plate-m", "0.12", "--force")).items()}
    params = load_params(pf)
    cfg = FlightConfig.model_validate(ODD_CONFIG)
    assert check_geometry(v, params, cfg, 0.12) < 1e-6
    # the module's own matrix and self-check agree with the test's
    plist = pc.px4_parameters(params, cfg, plate_m=0.12)
    assert np.allclose(pc.effectiveness({p.name: p.value for p in plist}, 0.3),
                       px4_effectiveness({p.name: p.value for p in plist}, 0.3))
    assert pc.geometry_error(plist, params, cfg, 0.12) < 1e-5


@pytest.mark.parametrize("mutation", ["PY sign", "PZ sign", "KM sign", "PX sign", "tilt sign",
                                      "motor order", "no CoM shift"])
def test_a_sign_or_frame_error_fails_the_geometry_check(tmp_path, mutation):
    pf, cf = params_file(tmp_path, ODD_PLATFORM), config_file(tmp_path, ODD_CONFIG)
    v = {k: val for k, (val, _) in written(
        tmp_path, ("--params", pf, "--config", cf, "--plate-m", "0.12")).items()}
    params, cfg = load_params(pf), FlightConfig.model_validate(ODD_CONFIG)
    for k in range(8):
        if mutation == "PY sign":  # y left in FRD, as if FLU's y were kept
            v[f"CA_ROTOR{k}_PY"] *= -1
        elif mutation == "PZ sign":
            v[f"CA_ROTOR{k}_PZ"] *= -1
        elif mutation == "KM sign":
            v[f"CA_ROTOR{k}_KM"] *= -1
        elif mutation == "PX sign":
            v[f"CA_ROTOR{k}_PX"] *= -1
        elif mutation == "no CoM shift":  # positions about O_B, not the CoM
            v[f"CA_ROTOR{k}_PX"] += params.com_ratio * 0.12
            v[f"CA_ROTOR{k}_PZ"] -= params.vertical.com_z_m
    if mutation == "tilt sign":
        v["CA_SV_TL0_MINA"], v["CA_SV_TL0_MAXA"] = -v["CA_SV_TL0_MAXA"], -v["CA_SV_TL0_MINA"]
    if mutation == "motor order":  # two PX4 motors swapped
        for s in ("PX", "PY", "PZ", "CT", "KM", "TILT"):
            v[f"CA_ROTOR0_{s}"], v[f"CA_ROTOR3_{s}"] = v[f"CA_ROTOR3_{s}"], v[f"CA_ROTOR0_{s}"]
    assert check_geometry(v, params, cfg, 0.12) > 1e-3


def test_a_positive_tilt_pushes_forward_and_front_thrust_pitches_up(tmp_path):
    """Closed forms in PX4's frame: the tilt's force along +x, a front-heavy thrust nose up."""
    v = {k: val for k, (val, _) in written(tmp_path).items()}
    cfg = FlightConfig()
    u = np.zeros(8)
    servo_controls(math.radians(30.0), cfg.servo, u)
    E = px4_effectiveness(v, float(u[0]))
    n = np.full(8, 0.5)
    ct = v["CA_ROTOR0_CT"]
    assert (E @ n)[3] == pytest.approx(4 * 0.5 * ct * math.sin(math.radians(30.0)))
    assert (E @ n)[5] == pytest.approx(-0.5 * ct * (4 + 4 * math.cos(math.radians(30.0))))
    E0 = px4_effectiveness(v, 0.0)  # servo mid-range = 0 deg for [-90, 90]
    front = np.array([1.0 if k not in BACK else 0.0 for k in range(8)])
    L = load_params().geometry.arm_x_m
    assert (E0 @ front)[1] == pytest.approx(4 * ct * L)  # pitch up (FRD +y) [N m]
    assert (E0 @ np.ones(8))[:3] == pytest.approx(np.zeros(3), abs=1e-9)  # hover: no moment


def test_outputs_follow_motors_index_and_servo_index(tmp_path):
    cfg = FlightConfig.model_validate(ODD_CONFIG)
    v = {k: val for k, (val, _) in written(
        tmp_path, ("--config", config_file(tmp_path, ODD_CONFIG))).items()}
    params = load_params()
    lam = np.linspace(0.2, 0.9, 8) * params.rotor.omega_max_rad_s**2
    control = motor_commands(params, cfg, lam)
    n_paper = lam / params.rotor.omega_max_rad_s**2  # T_i / T_max of paper rotor i
    for p in range(1, 9):  # channel p carries Motor FUNC-100, which must be paper rotor p
        func = int(v[f"PWM_MAIN_FUNC{p}"])
        assert func == 101 + cfg.motors.index[p - 1]
        assert control[func - 101] == pytest.approx(n_paper[p - 1])
    assert v["PWM_MAIN_FUNC9"] == 201 + cfg.servo.index
    assert len([k for k in v if "_FUNC" in k]) == 9


def test_thrust_model_factor_matches_the_motor_map(tmp_path):
    for motors, want in (({"thrust_model": "normalized_thrust", "thr_mdl_fac": 0.3}, 0.3),
                         ({"thrust_model": "throttle", "thr_mdl_fac": 0.3}, 0.0)):
        cfg = FlightConfig.model_validate({"motors": motors})
        got = {p.name: p.value for p in pc.px4_parameters(load_params(), cfg)}
        assert got["THR_MDL_FAC"] == pytest.approx(want)
    # normalized thrust through PX4's curve (inverted on the way out, THR_MDL_FAC = f) gives
    # the ESC the same signal as comshift's own inversion in throttle mode with PX4's f = 0
    params, f = load_params(), 0.3
    lam = np.linspace(0.05, 0.95, 8) * params.rotor.omega_max_rad_s**2
    norm = motor_commands(params, FlightConfig.model_validate(
        {"motors": {"thrust_model": "normalized_thrust", "thr_mdl_fac": f}}), lam)[:8]
    thr = motor_commands(params, FlightConfig.model_validate(
        {"motors": {"thrust_model": "throttle", "thr_mdl_fac": f}}), lam)[:8]
    b = 1.0 - f
    px4_signal = -b / (2 * f) + np.sqrt(b * b / (4 * f * f) + norm / f)
    assert px4_signal == pytest.approx(thr)


def test_offboard_loss_is_consistent_with_the_supervisor_and_the_sitl(tmp_path):
    from comshift.flight import sitl

    got = {p.name: p.value for p in pc.px4_parameters(load_params(), FlightConfig())}
    assert got["COM_OF_LOSS_T"] == sitl.OFFBOARD_LOSS_S == pc.OFFBOARD_LOSS_S
    assert got["COM_OF_LOSS_T"] > SupervisorConfig().odometry_timeout_s
    assert got["COM_OBL_RC_ACT"] == 5  # Hold
    slow = FlightConfig.model_validate({"supervisor": {"odometry_timeout_s": 0.5}})
    with pytest.raises(Exception, match="odometry timeout"):
        pc.px4_parameters(load_params(), slow, SupervisorConfig.from_mapping(slow.supervisor))


def test_dds_topics_lines_are_in_the_pinned_files_format():
    text = pc.dds_topics_text()
    assert text == ("  - topic: /fmu/out/esc_status\n"
                    "    type: px4_msgs::msg::EscStatus\n"
                    "    rate_limit: 100.\n")
    entry = yaml.safe_load("publications:\n" + text)["publications"][0]
    assert entry == {"topic": "/fmu/out/esc_status", "type": "px4_msgs::msg::EscStatus",
                     "rate_limit": 100.0}
    px4_msgs = pytest.importorskip("comshift.flight.px4_msgs")
    tp = px4_msgs.TOPICS["esc_status"]
    assert tp.ros_name() == entry["topic"] and not tp.in_default_yaml
    assert tp.type_name == "px4_msgs::msg::dds_::EscStatus_"


def test_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["px4-config", "--out", str(out)]) == 0
    before = (out / "comshift.params").read_text()
    (out / "comshift.params").write_text("mine\n")
    capsys.readouterr()
    assert main(["px4-config", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err
    assert (out / "comshift.params").read_text() == "mine\n"
    assert main(["px4-config", "--out", str(out), "--force"]) == 0
    assert (out / "comshift.params").read_text() == before
    assert sorted(p.name for p in out.iterdir()) == sorted(pc.RESULTS)


@pytest.mark.parametrize("args, words", [
    (("--plate-m", "-0.1"), "--plate-m"),
    (("--output-bank", "PWM_FMU"), "--output-bank"),
    (("--servo-channel", "4"), "--servo-channel"),
    (("--offboard-loss-s", "0.05"), "odometry timeout"),
    (("--offboard-loss-s", "90"), "60 s"),
    (("--config", "{servo}"), "servo.index"),
    (("--config", "{range}"), "tilt range"),
    (("--params", "{big}"), "CA_ROTOR0_CT"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, words):
    files = {"{servo}": lambda: config_file(tmp_path, {"servo": {"index": 2}}),
             "{range}": lambda: config_file(tmp_path, {"servo": {"tilt_min_deg": 10.0}}),
             "{big}": lambda: params_file(tmp_path, {"rotor.omega_max_rad_s": 3000.0})}
    args = tuple(files[a]() if a in files else a for a in args)
    assert main(["px4-config", "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comshift: error: ") and err.count("\n") == 1 and words in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------- names, file formats, hostile inputs
@pytest.mark.parametrize("name", [
    "CA_ROTOR0_KMM", "CA_ROTR0_KM", "CA_ROTOR0_km", "CA_ROTOR12_PX", "CA_SV_TL4_MINA",
    "CA_SV_TL_CNT", "PWM_MAIN_FUNC0", "PWM_MAIN_FUNC17", "PWM_FMU_FUNC1", "COM_OBL_ACT",
    "MOT_THR_MDL_FAC", "CA_ROTOR_COUNT ",
])
def test_a_misspelt_or_unknown_name_is_rejected(name):
    """Names PX4 1.17 does not define (COM_OBL_ACT: the pre-1.14 no-RC variant) are refused."""
    with pytest.raises(ComshiftInputError, match=r"not a parameter of PX4 v1\.17\.0"):
        pc.check_params([pc.Px4Param(name, 1.0, "test")])


@pytest.mark.parametrize("name, value, words", [
    ("PWM_MAIN_FUNC1", 113, "not one of PX4's values"),  # Motor 13: 1.17 has 12
    ("PWM_AUX_FUNC3", 209, "not one of PX4's values"),  # Servo 9: ActuatorServos has 8
    ("CA_ROTOR0_KM", 1.5, "outside PX4's range"),
    ("CA_ROTOR0_CT", -1.0, "outside PX4's range"),
    ("CA_SV_TL0_MINA", -91.0, "outside PX4's range"),
    ("CA_AIRFRAME", 8.5, "whole number"),
    ("CA_AIRFRAME", 16, "outside PX4's range"),
    ("COM_OBL_RC_ACT", 8, "outside PX4's range"),
    ("THR_MDL_FAC", math.nan, "not a finite number"),
    ("COM_OF_LOSS_T", 61.0, "outside PX4's range"),
])
def test_a_value_outside_px4s_definition_is_rejected(name, value, words):
    with pytest.raises(ComshiftInputError, match=words):
        pc.check_params([pc.Px4Param(name, value, "test")])


def test_a_name_twice_is_rejected():
    with pytest.raises(ComshiftInputError, match="set twice"):
        pc.check_params([pc.Px4Param("CA_AIRFRAME", 8, "a"), pc.Px4Param("CA_AIRFRAME", 8, "b")])


def test_the_command_writes_nothing_when_a_name_is_not_pinned(tmp_path, capsys, monkeypatch):
    """A name dropped from the pinned list (as a typo in the writer would be): exit 2, no file."""
    full = pc.pinned()
    monkeypatch.setattr(pc, "pinned", lambda: {k: v for k, v in full.items()
                                               if k != "CA_ROTOR3_KM"})
    assert main(["px4-config", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "CA_ROTOR3_KM" in err
    assert not (tmp_path / "out").exists()


def test_the_pinned_list_names_its_px4_sources():
    f = pc.pinned_file()
    assert f["repo"] == "PX4/PX4-Autopilot" and f["release"] == "v1.17.0"
    assert re.fullmatch(r"[0-9a-f]{40}", f["release_commit"])
    for group in ("sources", "allocation"):
        for key, src in f[group].items():
            assert re.fullmatch(r"[0-9a-f]{40}", src["commit"]), key
            assert src["path"].startswith("src/"), key
    used = {d["source"] for d in f["parameters"].values()}
    assert used <= set(f["sources"])
    names = pc.pinned()
    # instance ranges as PX4 numbers them: rotors 0..11, tilts 0..3, outputs from 1
    for n in ("CA_ROTOR0_PX", "CA_ROTOR11_TILT", "CA_SV_TL0_CT", "CA_SV_TL3_TD",
              "PWM_MAIN_FUNC1", "PWM_AUX_FUNC16"):
        assert n in names
    for n in ("CA_ROTOR12_PX", "CA_SV_TL4_TD", "PWM_MAIN_FUNC0", "CA_ROTOR${i}_PX"):
        assert n not in names
    assert all(re.fullmatch(r"[A-Z][A-Z0-9_]{1,15}", n) for n in names)


def test_rotor_geometry_from_the_platform_parameters_closed_form(tmp_path):
    """The written values recomputed here from the parameter file alone (odd platform, permuted
    motors, plate at 0.12 m): FRD positions from the CoM, CT = k_t,i Omega_max^2 and
    KM = +-k_b,i / k_t,i with the coaxial pair factors, tilt binding of the back rotors."""
    pf, cf = params_file(tmp_path, ODD_PLATFORM), config_file(tmp_path, ODD_CONFIG)
    v = {k: val for k, (val, _) in written(
        tmp_path, ("--params", pf, "--config", cf, "--plate-m", "0.12")).items()}
    p = load_params(pf)
    L, W, wmax = p.geometry.arm_x_m, p.geometry.arm_y_m, p.rotor.omega_max_rad_s
    zf, zb, zc = (ODD_PLATFORM["vertical.rotor_front_z_m"], ODD_PLATFORM["vertical.rotor_back_z_m"],
                  ODD_PLATFORM["vertical.com_z_m"])
    d = p.mass.plate_kg / p.mass.total_kg * 0.12  # CoM travel: m_S / m times the plate's
    # docs/conventions.md: rotors 1..8 at (x, y) in B (FLU); coaxial pairs (upper, lower)
    flu = {1: (L, -W), 2: (L, W), 3: (-L, W), 4: (-L, -W), 5: (-L, -W), 6: (L, -W), 7: (L, W),
           8: (-L, W)}
    lower_of_pair = {6: 0, 7: 1, 8: 2, 5: 3}
    for i, (x, y) in flu.items():
        k = ODD_CONFIG["motors"]["index"][i - 1]
        back = i in (3, 4, 5, 8)
        z = zb if back else zf
        assert v[f"CA_ROTOR{k}_PX"] == pytest.approx(x - d, abs=1e-7)
        assert v[f"CA_ROTOR{k}_PY"] == pytest.approx(-y, abs=1e-7)
        assert v[f"CA_ROTOR{k}_PZ"] == pytest.approx(-(z - zc), abs=1e-7)
        j = lower_of_pair.get(i)
        eta = 1.0 if j is None else (ODD_PLATFORM["rotor.coaxial_efficiency"]
                                     * ODD_PLATFORM["aero.pair_efficiency"][j])
        kappa = 1.0 if j is None else ODD_PLATFORM["aero.pair_drag_factor"][j]
        assert v[f"CA_ROTOR{k}_CT"] == pytest.approx(p.rotor.k_t * eta * wmax**2, rel=1e-6)
        spin = 1 if i % 2 else -1  # odd rotors CCW seen from above: PX4's KM > 0
        assert v[f"CA_ROTOR{k}_KM"] == pytest.approx(
            spin * p.rotor.k_b * kappa / (p.rotor.k_t * eta), rel=1e-6)
        assert v[f"CA_ROTOR{k}_TILT"] == (1 if back else 0)
        assert (v[f"CA_ROTOR{k}_AX"], v[f"CA_ROTOR{k}_AY"], v[f"CA_ROTOR{k}_AZ"]) == (0, 0, -1)
    assert v["CA_ROTOR_COUNT"] == 8 and v["CA_SV_TL0_TD"] == 0
    assert (v["CA_SV_TL0_MINA"], v["CA_SV_TL0_MAXA"]) == (-30.0, 90.0)


def test_px4_holds_the_tilt_where_comshift_commands_zero():
    """PX4's multirotor-with-tilt offset -1 - 2 MINA / (MAXA - MINA) (servo command with no tilt
    control) is comshift's servo command for 0 deg; yaw stays with differential thrust."""
    for data in ({}, ODD_CONFIG, {"servo": {"tilt_min_deg": -10.0, "tilt_max_deg": 45.0}}):
        cfg = FlightConfig.model_validate(data)
        v = {p.name: p.value for p in pc.px4_parameters(load_params(), cfg)}
        lo, hi = v["CA_SV_TL0_MINA"], v["CA_SV_TL0_MAXA"]
        u = np.zeros(8)
        servo_controls(0.0, cfg.servo, u)
        assert -1.0 - 2.0 * lo / (hi - lo) == pytest.approx(u[cfg.servo.index])
        assert v["CA_SV_TL0_CT"] == 0  # None: PX4 neither yaws nor pitches with the tilt
        # the bound rotors sit on both sides of x: a yaw sign from their y would be meaningless
        ys = {np.sign(v[f"CA_ROTOR{k}_PY"]) for k in range(8) if v[f"CA_ROTOR{k}_TILT"] == 1}
        assert ys == {-1.0, 1.0}


PARAMS_LINE = re.compile(r"1\t1\t([A-Z][A-Z0-9_]{1,15})\t(-?[0-9]+(?:\.[0-9]+)?)\t(6|9)")


def test_the_params_file_is_a_qgroundcontrol_parameter_file(tmp_path):
    """Five tab-separated fields per line (vehicle, component, name, value, MAV_PARAM_TYPE),
    comments only as whole '#' lines, ints written as whole numbers, floats as the float32."""
    written(tmp_path, ("--config", config_file(tmp_path, ODD_CONFIG)))
    text = (tmp_path / "out" / "comshift.params").read_text()
    assert text.endswith("\n") and "\r" not in text
    plist = {p.name: p for p in pc.px4_parameters(load_params(), FlightConfig.model_validate(
        ODD_CONFIG))}
    seen = []
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        m = PARAMS_LINE.fullmatch(line)
        assert m, repr(line)
        name, value, typ = m.groups()
        seen.append(name)
        spec = pc.pinned()[name]
        assert int(typ) == {"int32": 6, "float": 9}[spec.type]
        if spec.type == "int32":
            assert "." not in value
        assert np.float32(float(value)) == np.float32(plist[name].value), name
    assert seen == list(plist)


def test_the_rc_file_is_a_px4_startup_script(tmp_path):
    written(tmp_path)
    lines = (tmp_path / "out" / "comshift.rc").read_text().splitlines()
    assert lines[0] == "#!/bin/sh"
    sets = [ln for ln in lines if not ln.startswith("#") and ln.strip()]
    assert sets and all(re.fullmatch(r"param set-default [A-Z][A-Z0-9_]{1,15} -?[0-9.]+", ln)
                        for ln in sets)


def snake(name):
    """generate_dds_topics.py's rule: EscStatus -> esc_status (the uORB header and topic)."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def test_the_dds_entry_reads_as_px4s_generator_reads_it():
    """Pasted under `publications:` of a dds_topics.yaml laid out as PX4's, the entry is one more
    publication with only the keys the generator knows, the uORB topic its type names, and a
    publication interval of 10 ms."""
    file = ("publications:\n\n"
            "  - topic: /fmu/out/vehicle_status\n    type: px4_msgs::msg::VehicleStatus\n"
            "    rate_limit: 5.\n\n"
            + pc.dds_topics_text() +
            "\nsubscriptions:\n  - topic: /fmu/in/actuator_motors\n"
            "    type: px4_msgs::msg::ActuatorMotors\n")
    d = yaml.safe_load(file)
    assert [p["topic"] for p in d["publications"]] == ["/fmu/out/vehicle_status",
                                                       "/fmu/out/esc_status"]
    e = d["publications"][1]
    assert set(e) <= {"topic", "type", "rate_limit", "instance", "options"}
    assert e["topic"].startswith("/fmu/out/")
    base = e["type"].split("::")[-1]
    assert e["type"] == f"px4_msgs::msg::{base}"
    assert snake(base) == e["topic"].split("/")[-1] == "esc_status"
    assert e["type"].replace("::msg::", "::msg::dds_::") + "_" == "px4_msgs::msg::dds_::EscStatus_"
    assert isinstance(e["rate_limit"], float) and max(1, round(1000.0 / e["rate_limit"])) == 10
    # EscStatus is not a versioned message in 1.17: no _v<N> suffix on its topic
    from pathlib import Path

    msg = Path(__file__).parent / "data" / "px4_msgs" / "release-1.17" / "EscStatus.msg"
    assert "MESSAGE_VERSION" not in msg.read_text()


@pytest.mark.parametrize("args, words", [
    (("--plate-m", "nan"), "--plate-m"),
    (("--plate-m", "inf"), "--plate-m"),
    (("--plate-m", "0.5"), "--plate-m"),
    (("--plate-m", "zero"), "not a number"),
    (("--servo-channel", "x"), "not a whole number"),
    (("--servo-channel", "9.5"), "not a whole number"),
    (("--servo-channel", "17"), "--servo-channel"),
    (("--offboard-loss-s", "nan"), "--offboard-loss-s"),
    (("--offboard-loss-s", "1e9"), "60 s"),
    (("--output-bank", "pwm_main"), "--output-bank"),
    (("--config", "{missing}"), "no such file"),
    (("--config", "{notyaml}"), "YAML"),
    (("--config", "{dup}"), "motors.index"),
    (("--config", "{flat}"), "tilt_min_deg"),
    (("--params", "{missing}"), "no such file"),
])
def test_hostile_input_is_one_line_and_exit_2(tmp_path, capsys, args, words):
    def write(text):
        path = tmp_path / "in.yaml"
        path.write_text(text)
        return str(path)

    files = {"{missing}": lambda: str(tmp_path / "missing.yaml"),
             "{notyaml}": lambda: write(": : bad\n"),
             "{dup}": lambda: write("motors: {index: [0, 0, 1, 2, 3, 4, 5, 6]}\n"),
             "{flat}": lambda: write("servo: {tilt_min_deg: 0, tilt_max_deg: 0}\n")}
    args = tuple(files[a]() if a in files else a for a in args)
    assert main(["px4-config", "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comshift: error: ") and err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "out").exists()


def test_out_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["px4-config", "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err and f.read_text() == "x"


def test_a_failed_write_replaces_nothing_and_leaves_no_temporary_file(tmp_path, capsys,
                                                                       monkeypatch):
    import os

    out = tmp_path / "out"
    assert main(["px4-config", "--out", str(out)]) == 0
    before = {p.name: p.read_text() for p in out.iterdir()}
    real_fsync, calls = os.fsync, []

    def failing_fsync(fd):
        calls.append(fd)
        if len(calls) == 3:  # the third file: a full disk
            raise OSError(28, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", failing_fsync)
    cf = config_file(tmp_path, ODD_CONFIG)  # different content: a replaced file would show
    capsys.readouterr()
    assert main(["px4-config", "--out", str(out), "--config", cf, "--force"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left" in err
    assert {p.name: p.read_text() for p in out.iterdir()} == before  # no new file, none lost
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert main(["px4-config", "--out", str(out), "--config", cf, "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(pc.RESULTS)
    assert (out / "comshift.params").read_text() != before["comshift.params"]
