"""The reproduction pipeline end to end on a very short run (pipeline test, not physics)."""

import json
import re

from comshift.params import load_params
from comshift.report.reproduce import PAPER_FORCES, force_rows, reproduce, static_demand


def test_reproduce_end_to_end_smoke(tmp_path):
    data = reproduce(tmp_path, fast=True, engine="reference", smoke=True, say=lambda s: None)
    assert data["all_passed"], data["stages"]
    for f in ("report.md", "report.html", "results.json"):
        assert (tmp_path / f).stat().st_size > 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert set(res["scenarios"]) == {"scenario1", "scenario2"}
    assert {"phases", "outcome", "engine"} <= set(res["scenarios"]["scenario1"])
    assert len(res["hf"]) >= 5 and "tracking" in res
    # each run's log and summary are kept
    for name in ("freeflight-fast-v1", "scenario1-fast-v1", "scenario2-fast-v1"):
        assert (tmp_path / "runs" / name / "log.parquet").exists()
        assert (tmp_path / "runs" / name / "summary.json").exists()
    html = (tmp_path / "report.html").read_text()
    # self-contained: every src is an embedded image, no reference to a file or a server
    srcs = re.findall(r'src="([^"]+)"', html)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "href=" not in html
    md = (tmp_path / "report.md").read_text()
    for link in re.findall(r"\]\(([^)]+)\)", md):
        assert (tmp_path / link).exists(), link
    assert "SMOKE TEST" in md and "FAST-FORM" in md
    # every figure is embedded in the page; "ran" is not "agrees"; the default platform named
    figs = [f for f in (tmp_path / "figures").iterdir() if f.suffix == ".png"]
    assert len(srcs) == len(figs) == len(res["figures"]) and "stability" in res["figures"]
    for rel in res["figures"].values():
        assert f"]({rel})" in md
    assert "| stage | ran |" in md and "not that its numbers agree" in md
    assert "the bundled default platform" in md
    # the stability section comes from the linearised push, not from a fixed formula
    assert "9.3 N: that drops" in md and "Stability of the push" in md
    crit = res["stability"]["cases"]["implemented"]["critical_N"]
    assert set(crit) >= {"yaw", "pitch", "creep"}
    assert (tmp_path / "figures" / "stability.png").exists()
    # the approach transient and the force estimate under a shared and a mixed thrust model
    assert res["impact"]["t_contact_s"] is not None and res["impact"]["peak_N"] > 0
    pl = res["estimate"]["pipeline"]
    assert abs(pl["shared"]["stand_bias"] - 2 / 1.85) < 1e-12
    assert pl["shared"]["controller_eta"] == 1.0 and pl["controller_knows_eta"][
        "controller_eta"] == 0.85
    assert len(res["estimate"]["ratios"]) == 7 and res["estimate"]["gain"]["g"] > 1
    assert "one consistent thrust model" in md and "approach transient" in md
    # the S1/S2 contrast with the identified unknowns (issue 24): a calibrated platform file,
    # both scenarios judged beside the bundled assumptions, the unexplained observations named
    idt = res["identified"]
    assert (tmp_path / idt["platform_file"]).exists() and idt["n_sets"] == 2
    assert {r["scenario"] for r in idt["rows"]} == {"scenario1", "scenario2"}
    assert "The paper's contrast with the identified unknowns" in md
    assert "Why no rotor limit gives the contrast (statics)" in md


def test_a_failing_stage_is_reported_and_the_rest_runs(tmp_path, monkeypatch):
    import comshift.report.reproduce as rp

    def boom(*a, **k):
        raise RuntimeError("free flight exploded")

    monkeypatch.setattr(rp, "tracking_metrics", boom)
    data = reproduce(tmp_path, fast=True, engine="reference", smoke=True, say=lambda s: None)
    assert not data["all_passed"]
    failed = [s for s in data["stages"] if not s["ok"]]
    assert len(failed) == 1 and "exploded" in failed[0]["message"]
    assert "scenario1" in data["scenarios"]  # later stages still ran
    assert "exploded" in (tmp_path / "report.md").read_text()


def test_static_demand_closed_form():
    p = load_params()
    a, c = static_demand(p, 0.8)
    m, g = p.mass.total_kg, p.gravity_m_s2
    assert a["front_rotor_N"] * 4 == m * g / 2
    assert 4 * c["front_rotor_N"] - 4 * a["front_rotor_N"] > 0  # front loaded when CoM forward
    assert c["back_rotor_N"] < a["back_rotor_N"]  # back freed


def test_force_rows_cover_the_papers_depths():
    rows = force_rows({})
    assert [r["dp_m"] for r in rows if r["scenario"] == "scenario1"] == [0.6, 0.6, 0.8, 1.0, 1.2]
    assert [r["f_paper_N"] for r in rows] == [e[2] for k in PAPER_FORCES for e in PAPER_FORCES[k]]


def test_sensitivity_reruns_run_on_the_process_pool(monkeypatch):
    import comshift.report.reproduce as rp

    monkeypatch.setattr(rp, "SENSITIVITY", [("nominal", {})])
    rows = rp.sensitivity("reference", fast=True, say=lambda s: None)
    assert [r["plate_l_m"] for r in rows] == [0.0, 0.18]
    K, k = 22.0, 3000.0
    for r in rows:
        assert r["outcome"] == "complete" and r["stable"]
        assert abs(r["f_mean_N"] - K * 0.8 / (1 + K / k)) < 0.02 * K * 0.8


def test_reproduce_for_another_platform_names_it_and_its_differences(tmp_path):
    pfile = tmp_path / "octo.yaml"
    pfile.write_text("name: octo-4.2\nmass: {total_kg: 4.2, plate_kg: 1.2}\n"
                     "rotor: {thrust_max_n: 9}\n")
    out = tmp_path / "rep"
    data = reproduce(out, fast=True, engine="reference", smoke=True, say=lambda s: None,
                     params_file=str(pfile))
    diff = {d["key"]: d for d in data["platform"]["differences"]}
    assert diff["mass.total_kg"]["value"] == 4.2 and diff["mass.total_kg"]["paper_value"] == 3.12
    assert diff["rotor.thrust_max_n"]["value"] == 9.0 or abs(
        diff["rotor.thrust_max_n"]["value"] - 9.0) < 1e-9
    assert diff["inertia.ixx_kgm2"]["source"].startswith("layout")
    assert "control.K_p" not in diff and "mass.plate_kg" in diff
    md = (out / "report.md").read_text()
    assert "Platform: octo-4.2" in md and "| mass.total_kg | 4.2 | 3.12 |" in md
    assert f"sha1 {data['provenance']['params_hash']}" in md and str(pfile.resolve()) in md
    # the header names this platform, never the bundled default; the two hashes are told apart
    head = md.split("## Stages")[0]
    assert "bundled default platform" not in head and "your platform `octo-4.2`" in head
    assert f"file sha1 {data['platform']['params_file_sha1']}" in md
    assert "resolved-parameter sha1" in md
    # the runs were on that platform
    s1 = json.loads((out / "runs" / "scenario1-fast-v1" / "summary.json").read_text())
    assert s1["provenance"]["plant_params"]["mass"]["total_kg"] == 4.2
    # its plate range (0.177 m, from its frame and masses) ends short of the paper's 0.18 m: the
    # scenario drives the plate to its end, and the report says so
    top = s1["provenance"]["plant_params"]["plate"]["operational_max_m"]
    assert top < 0.18 and max(p["plate_l_m"] or 0 for p in s1["phases"]) <= top + 1e-6
    assert f"ends at {top:.4g} m" in md
    assert data["provenance"]["params_file"] == str(pfile.resolve())
    # the wrench analysis used the platform: G0 = m g, T2 = 4 x 9 N
    w = data["wrench"]
    assert abs(w["f_c_at_r_l_0_N"] - 36.0) < 1e-9


def test_a_creeping_push_is_not_labelled_stable():
    """The report's stability label sees creep (tip slip, yaw or pitch drift), not only f."""
    from comshift.report.reproduce import stable
    from comshift.sweep.verdict import TIP_SLIP_MAX_M, YAW_DRIFT_MAX_RAD

    steady = {"f_contact_mean_N": 13.0, "f_contact_std_N": 0.2, "contact_fraction": 1.0,
              "tip_slip_m": 0.0, "yaw_drift_rad": 0.0, "pitch_drift_rad": 0.0}
    assert stable(steady)
    assert not stable({**steady, "tip_slip_m": 2 * TIP_SLIP_MAX_M})
    assert not stable({**steady, "yaw_drift_rad": 2 * YAW_DRIFT_MAX_RAD})
    assert not stable({**steady, "f_contact_std_N": 2.0})


def test_a_rerun_that_could_not_run_says_why_in_the_contrast_table():
    from comshift.report.write import differences

    rows = [{"variation": "thrust limit", "plate_l_m": l, "dp_m": 0.8, "outcome": o,
             "error": e, "f_mean_N": None, "f_std_N": None, "contact_fraction": None,
             "stable": False}
            for l, o, e in ((0.0, "complete", None),
                            (0.18, "error", "ComshiftInputError: plate_l_m = 0.18 m is beyond"))]
    rows[0]["f_mean_N"], rows[0]["stable"] = 17.5, True
    blocks = differences({"forces": [], "sensitivity": rows, "figures": {}})
    table = next(b for b in blocks if b[0] == "table")
    (line,) = table[2]
    assert line[1] == "complete" and line[5].startswith("error: ComshiftInputError: plate_l_m")
