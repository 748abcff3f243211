"""Numbers as table cells (:mod:`comshift.text`): one formatter for the report and the matrix."""

from __future__ import annotations

import math

import pytest

from comshift.report import write
from comshift.sweep import faults
from comshift.text import cell_text


@pytest.mark.parametrize(("v", "digits", "text"), [
    (12.345, 1, "12.3"), (12.355, 2, "12.36"), (-0.004, 2, "-0.00"), (3.0, 0, "3"),
    (None, 2, "-"), (math.nan, 2, "-"), (math.inf, 1, "-"), (-math.inf, 1, "-"),
    (True, 2, "yes"), (False, 1, "no"), (7, 2, "7"), ("dp_0.6", 2, "dp_0.6"),
])
def test_cell_text(v, digits, text):
    assert cell_text(v, digits) == text


def test_default_is_two_decimals():
    assert cell_text(math.pi) == "3.14"


def test_report_and_fault_matrix_share_the_formatter():
    assert write._f is cell_text  # the report's text and tables
    rows = [{"fault": 0, "label": "rotor 1 out", "moment": "m", "outcome": "recovered",
             "f_kept_N": 2.25, "f_kept_frac": 0.5, "push_lost_s": None, "recover_s": math.nan,
             "supervisor_caught": True, "supervisor_failsafe": "land",
             "supervisor_caught_s": 0.125}]
    line = faults.table(rows, ["m"]).splitlines()[2]
    assert line == "| rotor 1 out | recovered, keeps 2.2 N (50 %), back - s; sup. land +0.12 s |"
