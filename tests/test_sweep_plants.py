"""``comshift analyze plants``: the reference plant against MuJoCo over a grid of pushes."""

from __future__ import annotations

import csv
import json
import math

import pytest

from comshift.cli import main
from comshift.model.push import static_push_force_n
from comshift.params import load_params
from comshift.sweep import plants as pl


def _result(verdict: str, f: float, slip: float = 0.1) -> pl.EngineResult:
    return pl.EngineResult(outcome="complete", verdict=verdict, f_steady_N=f, f_std_N=0.1,
                           slip_mm=slip, pitch_deg=0.0, friction_share=0.0, f_z_N=0.0,
                           e_z_m=0.0, saturated_fraction=0.0, impact_peak_N=20.0,
                           pitch_drift_deg=0.1, yaw_drift_deg=0.1)


def test_grid_is_the_product_of_its_axes_in_order():
    g = pl.grid([0.6, 1.2], [0.0], [0.2, 0.8], [0.0, 13.0], [None, 9.0])
    assert len(g) == 2 * 1 * 2 * 2 * 2
    assert g[0] == pl.Push(0.6, 0.0, 0.2, 0.0, None)
    assert g[1].thrust_max_n == 9.0 and g[-1] == pl.Push(1.2, 0.0, 0.8, 13.0, 9.0)
    assert g[1].sets() == {"params.contact.friction": 0.2, "thrust_max": 9.0}
    assert "thrust_max" not in g[0].sets()


def test_flat_row_has_every_column_and_the_differences():
    r = pl.PlantRow(pl.Push(1.2, 0.18, 0.4, 0.0), 26.2,
                    {"reference": _result("stable", 26.0, 0.2),
                     "mujoco": _result("creeping", 25.0, 6.0)})
    f = r.flat()
    assert tuple(f) == pl.COLUMNS
    assert f["df_N"] == pytest.approx(-1.0) and f["dslip_mm"] == pytest.approx(5.8)
    assert f["agree"] is False
    assert set(pl.TEXT_COLUMNS) <= set(f)


def test_largest_disagreements_put_verdicts_first_then_the_force_gap():
    same_big = pl.PlantRow(pl.Push(2.0, 0.0, 0.8, 0.0), 43.7,
                           {"reference": _result("stable", 43.0),
                            "mujoco": _result("stable", 33.0)})
    differ = pl.PlantRow(pl.Push(2.0, 0.0, 0.8, 13.0), 43.7,
                         {"reference": _result("creeping", 43.0),
                          "mujoco": _result("flipped", 44.0)})
    small = pl.PlantRow(pl.Push(0.6, 0.0, 0.8, 0.0), 13.1,
                        {"reference": _result("stable", 13.1),
                         "mujoco": _result("stable", 13.0)})
    assert pl.largest_disagreements([small, same_big, differ], 2) == [differ, same_big]
    assert "flipped" in pl.describe(differ)


@pytest.mark.parametrize(("args", "needle"), [
    (["--dp", "1,abc"], "--dp 1,abc: must be numbers"),
    (["--friction", "-1"], "--friction -1: 1..100 values, each in [0, 10]"),
    (["--pitch", "90"], "--pitch 90: 1..100 values, each in [-60, 60]"),
    (["--plates", "5"], "--plates 5: 1..100 values"),
    (["--thrust-max", "0"], "--thrust-max 0: 1..100 values"),
    (["--hold", "nan"], "--hold nan: must be in [4, 600] s"),
    (["--chunk", "0"], "--chunk 0: must be in 1..200"),
    (["--mujoco-impratio", "0.5"], "--mujoco-impratio 0.5: must be in [1, 10000]"),
    (["--json", "out.txt"], "--json out.txt: the file name must end in .json"),
    (["--csv", "/no/such/folder/t.csv"], "folder /no/such/folder does not exist"),
    (["--dp", ",".join(["1"] * 100), "--friction", ",".join(["0.5"] * 21)],
     "pushes, more than 2000"),
])
def test_hostile_input_is_one_line_and_exit_2(capsys, args, needle):
    assert main(["analyze", "plants", *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_compare_refuses_an_empty_grid_and_an_unknown_engine():
    from comshift.errors import ComshiftInputError

    with pytest.raises(ComshiftInputError, match="empty"):
        pl.compare([])
    with pytest.raises(ComshiftInputError, match="engine"):
        pl.compare(pl.grid([0.6], [0.0], [0.4], [0.0]), engines=("bullet",))


# --- full tier: simulations on both plants ----------------------------------------------------
def test_both_plants_hold_the_closed_form_static_push(tmp_path, capsys):
    """At a nominal level push (dp 0.6 m, plate 0, mu 0.4) both plants hold K_x dp / (1 + K_x
    / k) within 2 %, with the tip stuck and the sweeps' verdict ``stable``; the CLI writes the
    table's columns to CSV and JSON."""
    out_csv, out_json = tmp_path / "p.csv", tmp_path / "p.json"
    assert main(["analyze", "plants", "--dp", "0.6", "--plates", "0", "--friction", "0.4",
                 "--pitch", "0", "--hold", "8", "--quiet", "--csv", str(out_csv),
                 "--json", str(out_json)]) == 0
    p = load_params()
    f_cf = static_push_force_n(0.6, p.control.K_p[0], p.contact.stiffness_n_m)
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == 1 and tuple(rows[0]) == pl.COLUMNS
    r = rows[0]
    assert float(r["f_static_N"]) == pytest.approx(f_cf)
    for e in ("ref", "mj"):
        assert float(r[f"{e}_f_steady_N"]) == pytest.approx(f_cf, rel=0.02), e
        assert r[f"{e}_verdict"] == "stable", e
        assert float(r[f"{e}_slip_mm"]) < 5.0
        assert abs(float(r[f"{e}_pitch_deg"])) < 1.0
    data = json.loads(out_json.read_text())
    assert data["rows"][0]["ref_verdict"] == "stable" and data["engines"] == list(pl.ENGINES)
    assert "largest disagreements" in capsys.readouterr().out


def test_the_loophole_push_leans_on_friction_on_the_reference_plant():
    """Issue 24's loophole: dp 2 m, plate 0, the body pitched 13 deg nose down. The reference
    plant holds the push with the wall's friction carrying part of the weight (f_z > 0, the tip
    stuck, far inside the cone) and fails once mu f_n is below that share; MuJoCo's tip, under
    the same tangential load, slides and the vehicle flips (a limit of the reference plant's
    creep-free stick, README "Where the plants disagree")."""
    pushes = pl.grid([2.0], [0.0], [0.8, 0.1], [13.0])
    rows, _ = pl.compare(pushes, hold_s=10.0)
    held, low_mu = rows[0].by_engine, rows[1].by_engine
    ref = held["reference"]
    assert ref.outcome == "complete" and ref.slip_mm < 5.0
    assert ref.f_z_N > 3.0 and 0.1 < ref.friction_share < 0.8  # leaning, not slipping
    assert ref.f_steady_N == pytest.approx(rows[0].f_static_N, rel=0.05)
    assert ref.pitch_deg > 10.0
    assert held["mujoco"].verdict in ("flipped", "creeping") and held["mujoco"].slip_mm > 20.0
    # without the friction to lean on the reference plant loses it too
    assert low_mu["reference"].verdict != "stable"
    assert math.isfinite(rows[1].f_static_N)


def test_mujoco_with_a_stiff_friction_holds_the_lean_as_the_reference_plant():
    """The loophole's disagreement is MuJoCo's soft friction, not the reference plant's stick:
    MuJoCo's default (pyramidal cone, impratio 1) lets the leaning tip slide and the vehicle
    flip; with an elliptic cone and impratio 50 (a stiffer friction) the same push holds, with
    the reference plant's force, pitch and vertical friction force, and the model's MJCF is
    the usual one again after the block."""
    from comshift.params import load_params as lp
    from comshift.sim.contact import Wall
    from comshift.sim.mujoco_model import build_mjcf

    before = build_mjcf(lp(), wall=Wall((1.0, 0.0, 0.0)))
    rows, _ = pl.compare(pl.grid([2.0], [0.0], [0.8], [13.0]), hold_s=10.0,
                         mujoco_friction=("elliptic", 50.0))
    assert build_mjcf(lp(), wall=Wall((1.0, 0.0, 0.0))) == before
    assert 'impratio="50"' not in before and 'cone=' not in before
    ref, mj = rows[0].by_engine["reference"], rows[0].by_engine["mujoco"]
    assert mj.outcome == "complete" and mj.slip_mm < 5.0
    assert mj.f_steady_N == pytest.approx(ref.f_steady_N, rel=0.02)
    assert mj.pitch_deg == pytest.approx(ref.pitch_deg, abs=1.0)
    assert mj.f_z_N == pytest.approx(ref.f_z_N, abs=1.5) and mj.f_z_N > 3.0


def test_friction_options_refuse_what_mujoco_has_not():
    from comshift.errors import ComshiftInputError
    from comshift.sim.mujoco_model import friction_options

    with pytest.raises(ComshiftInputError, match="cone"):
        with friction_options("conical", 1.0):
            pass
    with pytest.raises(ComshiftInputError, match="impratio"):
        with friction_options("elliptic", 0.5):
            pass
