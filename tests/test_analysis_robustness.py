"""Nonlinear margins of a steady push (issue 24 item 2): what the linearisation cannot see, and
the stability JSON's words for what it can."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from comshift.analysis import robustness as rb
from comshift.analysis import stability as st
from comshift.errors import ComshiftInputError

X_T = 0.6


def test_margin_words_and_fields():
    assert rb._margin([1.0, 2.0, 3.0], [True, True, False], "N") == (
        2.0, "2 N (fails at 3)", False, False)
    m, text, none, beyond = rb._margin([1.0, 2.0], [False, True], "N s")
    assert m is None and none and not beyond and text.startswith("none survives")
    m, text, none, beyond = rb._margin([1.0, 2.0], [True, True], "N")
    assert m == 2.0 and beyond and not none and "beyond the grid" in text


def test_friction_decides_a_finite_sideways_push():
    """The review's case: a 3 N, 0.3 s sideways step at the tip of a 13 N push slides the tip
    off at mu 0.02 and is survived at mu 0.4, where the linearisation sees neither. Closed
    form: a step below mu f_n is held by friction alone, so every one below 0.9 mu f_n
    survives; a sideways impulse survived on the slippery wall is survived on the rough one."""
    rows = rb.margins(frictions=(0.02, 0.4), dps_m=(0.6,), plates_m=(0.0,),
                      steps_n=(0.15, 3.0, 4.5), impulses_n_s=(0.05, 0.5, 2.0), settle_s=4.0,
                      after_s=3.0)
    by = {(r.kind, r.friction): r for r in rows}
    for r in rows:
        assert r.f_push_N == pytest.approx(13.1, abs=0.3)  # K_x dp through the foam
    lo, hi = by[("step", 0.02)], by[("step", 0.4)]
    assert hi.survived == [True, True, True] and hi.beyond_grid
    assert lo.survived[1] is False and lo.slide_m[1] > 0.05 > hi.slide_m[1]
    for r in (lo, hi):
        for size, ok in zip(r.sizes, r.survived, strict=True):
            if size < 0.9 * r.friction * r.f_push_N:
                assert ok, (r.friction, size)
    imp_lo, imp_hi = by[("impulse", 0.02)], by[("impulse", 0.4)]
    assert all(h or not lw for lw, h in zip(imp_lo.survived, imp_hi.survived, strict=True))
    assert imp_hi.survived[0]


def test_input_errors():
    with pytest.raises(ComshiftInputError, match="kind"):
        rb.margins(kinds=("shove",))
    with pytest.raises(ComshiftInputError, match="increasing"):
        rb.margins(kinds=("impulse",), impulses_n_s=(1.0, 0.5))


# ---------------------------------------------------------------- the linearisation's words
def _coords():
    # z = [rot (3), p (3), v (3), w (3)]
    return SimpleNamespace(i_rot=[0, 1, 2], i_p=[3, 4, 5], i_v=[6, 7, 8, 9, 10, 11],
                           nyquist=math.pi * 250.0)


def _mode(p=(0, 0, 0), rot=(0, 0, 0)):
    v = np.zeros(12, dtype=complex)
    v[3:6], v[0:3] = p, rot
    return v


def test_mode_labels_from_where_the_body_turns():
    """A turn about the pinned tip (p_y = -x_T psi), about O_B, or a sideways translation; the
    pose's argmax alone cannot tell the pinned-tip turn (|p_y| = x_T |psi|) from a translation."""
    c = _coords()
    psi = 0.01
    assert st.mode_label(_mode(p=(0, -X_T * psi, 0), rot=(0, 0, psi)), 2.0, c, X_T) == "yaw"
    assert st.mode_label(_mode(p=(0, -1.01 * X_T * psi, 0), rot=(0, 0, psi)), 2.0, c,
                         X_T) == "yaw"
    assert st.mode_label(_mode(rot=(0, 0, psi)), 2.0, c, X_T) == "yaw"
    assert st.mode_label(_mode(p=(0, 0.01, 0)), 2.0, c, X_T) == "y"
    assert st.mode_label(_mode(p=(0, 3 * X_T * psi, 0), rot=(0, 0, psi)), 2.0, c, X_T) == "y"
    assert st.mode_label(_mode(rot=(0.0, psi, 0)), 2.0, c, X_T) == "pitch"
    # creep: a slow lateral oscillation with the tip sliding; a slow real root is not creep
    slide = _mode(p=(0, 0.01, 0), rot=(0, 0, 0.001))
    assert st.mode_label(slide, complex(0.01, 0.1), c, X_T) == "creep"
    assert st.mode_label(slide, complex(0.05, 0.0), c, X_T) == "y"
    assert st.mode_label(_mode(p=(0, 0.004, 0), rot=(0, 0, 0.01)), complex(0.05, 0.0), c,
                         X_T) == "yaw"


def test_critical_forces_in_words_not_negative_numbers():
    out = st.split_critical({"yaw": -4.0, "pitch": 15.1, "creep": None}, (4.0, 8.0))
    assert out["critical_N"] == {"yaw": None, "pitch": 15.1, "creep": None}
    assert out["unstable_from_first_force"] == ["yaw"] and out["first_force_N"] == 4.0
    assert "local" in st.LOCAL_NOTE and "--margin" in st.LOCAL_NOTE


def test_cli_margin_json_and_report_words():
    import json
    import subprocess
    import sys

    from comshift.report.write import _margin_items

    out = subprocess.run(
        [sys.executable, "-m", "comshift", "analyze", "stability", "--forces", "4:8:2",
         "--friction", "0", "--margin", "--margin-friction", "0.4", "--margin-dp", "0.6",
         "--json"], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    assert "local" in data["local"] and data["unstable_from_first_force"] == []
    assert all(v is None or v > 0 for v in data["critical_N"].values())
    rows = {r["kind"]: r for r in data["nonlinear_margins"]}
    assert rows["step"]["margin"] == 5.0  # mu f_n = 0.4 x 13.1 N: 5 N held, 7.5 N not
    assert rows["step"]["margin_text"] == "5 N (fails at 7.5)"
    text = _margin_items({"margins": data["nonlinear_margins"]})[0]
    assert "These thresholds are local" in text and "5 N (fails at 7.5)" in text
    bad = subprocess.run([sys.executable, "-m", "comshift", "analyze", "stability", "--margin",
                          "--margin-friction", "-1"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--margin-friction" in bad.stderr
