"""``comshift simulate`` and ``comshift rerun`` through ``comshift.cli.main`` (issue 14)."""

import json
from pathlib import Path

from comshift.cli import main

EXAMPLE = Path(__file__).parents[1] / "examples" / "prioritised_allocator.py"
SHORT = ["--engine", "reference", "--set", "phases.0.duration_s=4", "--quiet", "--no-figures"]


def test_simulate_with_a_platform_and_an_allocator_then_rerun(tmp_path, capsys, monkeypatch):
    f = tmp_path / "octo.yaml"
    f.write_text("name: octo\nmass: {total_kg: 4.2, plate_kg: 1.2}\nrotor: {thrust_max_n: 9}\n"
                 "contact: {stiffness_n_m: 8000.0}\n")
    out = tmp_path / "run"
    # the plate's range follows this frame and masses (0.177 m): a target inside it
    argv = ["simulate", "push_map_fast", "--params", str(f), *SHORT,
            "--set", "phases.plate.plate_target_m=0.17", "--out", str(out),
            "--allocator", f"{EXAMPLE}:PrioritisedAllocator"]
    monkeypatch.setattr("sys.argv", ["/usr/local/bin/comshift", *argv])
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "impact peak" not in text  # --quiet: the outcome line only, the impacts in the file
    s = json.loads((out / "summary.json").read_text())
    prov = s["provenance"]
    assert prov["allocator"].endswith("prioritised_allocator.py:PrioritisedAllocator")
    assert prov["params_file"] == str(f.resolve())
    assert prov["command"].startswith("comshift simulate push_map_fast --params ")
    assert prov["command"].endswith("prioritised_allocator.py:PrioritisedAllocator")
    assert prov["plant_params"]["inertia"]["iyy_slope_kg"] == 1.2 * (1 - 1.2 / 4.2)
    assert s["contacts"][0]["peak_force_N"] > s["phases"][2]["f_contact_max_N"] * 0.99
    capsys.readouterr()
    assert main(["rerun", str(out)]) == 2  # the record's plug-in is never imported from it
    assert "pass --allocator" in capsys.readouterr().err
    assert main(["rerun", str(out), "--allocator", f"{EXAMPLE}:PrioritisedAllocator"]) == 0
    assert "log identical to" in capsys.readouterr().out


def test_simulate_allocator_names_and_bad_plugins(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["simulate", "push_map_fast", *SHORT, "--out", str(out),
                 "--allocator", "bounded"]) == 0
    assert json.loads((out / "summary.json").read_text())["provenance"]["allocator"] == "bounded"
    capsys.readouterr()
    assert main(["simulate", "push_map_fast", *SHORT, "--controller", "no.such:Thing"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("comshift: error: --controller no.such:Thing: cannot import")
    assert "\n" not in err


def test_paper_values_kept_for_another_vehicle_print_one_warning_line(tmp_path, capsys):
    f = tmp_path / "w.yaml"
    f.write_text("mass: {total_kg: 4.2}\ninertia: {model: fit}\n")
    assert main(["params", "check", str(f)]) == 0
    err = capsys.readouterr().err
    # one line per warning: the paper's inertia fits, and the paper's gains on this vehicle
    lines = err.strip().split("\n")
    assert len(lines) == 2 and all(ln.startswith("comshift: warning:") for ln in lines)
    assert "keep the paper's values" in lines[0] and "keep the paper's gains" in lines[1]


def test_the_contact_line_gives_the_impact_in_weights(tmp_path, capsys):
    import re

    out = tmp_path / "r"
    argv = ["simulate", "push_map_fast", *[a for a in SHORT if a != "--quiet"], "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    m = re.search(r"impact peak ([\d.]+) N \(([\d.]+) m g\)", text)
    assert m, text
    prov = json.loads((out / "summary.json").read_text())["provenance"]["plant_params"]
    weight = prov["mass"]["total_kg"] * prov["gravity_m_s2"]
    assert float(m.group(2)) == round(float(m.group(1)) / weight, 2) or \
        abs(float(m.group(2)) - float(m.group(1)) / weight) < 0.006
