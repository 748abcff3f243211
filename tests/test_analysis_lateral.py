"""``comshift analyze lateral`` (issue 24 item 3): a lateral CoM offset the controller does not
know, with the paper's K_I,x = 0, against the closed forms."""

import math
import subprocess
import sys

import pytest

from comshift.analysis.lateral import lateral_effect
from comshift.params import load_params

P = load_params()


def test_lateral_effect_matches_the_closed_forms():
    rows = lateral_effect(offsets_m=(0.0, 0.01), dps_m=(0.6,), plates_m=(0.0,))
    by = {(r.case, r.com_y_m): r for r in rows}
    assert {r.outcome for r in rows} == {"complete"}
    m, g = P.mass.total_kg, P.gravity_m_s2
    cf = -m * g * 0.01 / P.control.K_R[0]  # e_R,x [rad]: -3.5 deg
    e_y = (m * g) ** 2 * 0.01 / (P.control.K_R[0] * P.control.K_p[1])  # 8.5 cm
    hover, push, pinned = by[("hover", 0.01)], by[("push", 0.01)], by[("pinned", 0.01)]
    for r in (hover, push, pinned):
        assert r.e_R_x_deg == pytest.approx(math.degrees(cf), rel=0.05)
        assert r.e_R_x_closed_form_deg == pytest.approx(math.degrees(cf), rel=1e-12)
    # free flight: the body levels, the position errs toward the heavy side (+y for y_c > 0)
    assert abs(hover.roll_deg) < 0.05 * abs(math.degrees(cf))
    assert hover.e_y_m == pytest.approx(e_y, rel=0.05)
    assert hover.e_y_closed_form_m == pytest.approx(e_y)
    # approached in free flight the push inherits it: level, e_y, no sideways force at the tip
    assert abs(push.roll_deg) < 0.05 * abs(math.degrees(cf))
    assert push.e_y_m == pytest.approx(e_y, rel=0.05)
    assert abs(push.f_y_N) < 0.05 and push.friction_demand < 0.02
    # the set point moved onto the stuck tip: rigidly the tip would hold m g sin|e_R,x|; the
    # vehicle yaws about the stuck tip instead (psi < 0, O_B moves +y), the impedance's demand
    # returns and the tip takes a small share
    assert pinned.f_y_rigid_N == pytest.approx(m * g * math.sin(cf)) and pinned.f_y_rigid_N < -1
    assert pinned.yaw_deg < -1.0 and 0.0 < pinned.e_y_m < e_y
    assert abs(pinned.f_y_N) < 0.3 * abs(pinned.f_y_rigid_N)
    assert 0.0 < pinned.friction_demand < 1.0 and pinned.slip_m < 0.02
    # the static balances, with the measured angles: roll carries K_y e_y, forces along y_W
    for r in (push, pinned):
        assert r.roll_deg == pytest.approx(r.roll_balance_deg, abs=0.1)
        assert r.f_y_N == pytest.approx(r.f_y_balance_N, abs=0.1)
    assert abs(pinned.roll_deg) > 0.3 * abs(math.degrees(cf))
    # no offset, nothing sideways
    for case in ("hover", "push", "pinned"):
        z = by[(case, 0.0)]
        assert abs(z.e_R_x_deg) < 0.05 and abs(z.f_y_N) < 0.05 and abs(z.e_y_m) < 0.005


def test_cli_refuses_bad_input_in_one_line():
    for bad in (["--offsets", "0.5"], ["--dp", "x"], ["--plates", "0.9"], ["--plot", "a.png"]):
        r = subprocess.run([sys.executable, "-m", "comshift", "analyze", "lateral", *bad],
                           capture_output=True, text=True, check=False)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, (bad, r.stderr)


def test_cli_json_has_no_nan():
    import json

    r = subprocess.run([sys.executable, "-m", "comshift", "analyze", "lateral", "--offsets",
                        "0.01", "--dp", "0.6", "--plates", "0", "--json"],
                       capture_output=True, text=True, check=True)
    rows = json.loads(r.stdout)["rows"]
    hover = next(x for x in rows if x["case"] == "hover")
    assert hover["friction_demand"] is None and hover["dp_m"] is None
    assert {x["case"] for x in rows} == {"push", "pinned", "hover"}
