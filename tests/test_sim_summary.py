"""Run summaries (:mod:`comshift.sim.summary`): impact metrics and provenance."""

import json

import numpy as np
import pandas as pd
import pytest

from comshift.scenarios import Scenario
from comshift.sim.phases import plan_phases
from comshift.sim.run import run
from comshift.sim.setup import resolve, setup_from_provenance
from comshift.sim.summary import SETTLE_WINDOW_S, contact_events
from conftest import push_scenario

RATE = 250.0


def _synthetic(contact, force):
    t = np.arange(len(contact)) / RATE
    return pd.DataFrame({"t_s": t, "in_contact": np.asarray(contact, float),
                         "f_n_N": np.asarray(force, float)})


def _plans():
    scn = Scenario.model_validate({"name": "s", "phases": [
        {"name": "a", "duration_s": 2.0}, {"name": "b", "duration_s": 100.0}]})
    return plan_phases(scn, 0.535)


def test_contact_events_count_bounces_peak_and_settling_on_a_known_log():
    n = round(10 * RATE)
    c, f = np.zeros(n), np.zeros(n)
    i0 = round(3 * RATE)  # touch at 3 s; off 3.2-3.3 s and 3.5-3.55 s (2 bounces); on to 9 s
    c[i0:round(9 * RATE)] = 1
    c[round(3.2 * RATE):round(3.3 * RATE)] = 0
    c[round(3.5 * RATE):round(3.55 * RATE)] = 0
    f[c > 0] = 20.0
    f[i0 + 5] = 64.0  # the impact spike
    f[round(4.0 * RATE):round(4.2 * RATE)] = 30.0  # a late transient: settled after it
    ev = contact_events(_synthetic(c, f), _plans())
    assert len(ev) == 1
    e = ev[0]
    assert e["t_touch_s"] == pytest.approx(3.0) and e["phase"] == "b"
    assert (e["peak_force_N"], e["t_peak_s"]) == (64.0, pytest.approx(3.0 + 5 / RATE))
    assert e["bounces"] == 2
    assert e["settle_time_s"] == pytest.approx(4.2 - 3.0, abs=1.5 / RATE)
    assert e["t_end_s"] == pytest.approx(9.0 - 1 / RATE)


def test_contact_events_split_on_long_gaps_and_never_settling_is_none():
    n = round(10 * RATE)
    c = np.zeros(n)
    c[round(1 * RATE):round(2 * RATE)] = 1  # episode 1
    c[round(5 * RATE):round(5 * RATE + SETTLE_WINDOW_S * RATE / 2)] = 1  # episode 2: too short
    f = np.where(c > 0, 10.0 + 5.0 * np.sin(np.arange(n)), 0.0)  # never steady
    ev = contact_events(_synthetic(c, f), _plans())
    assert [round(e["t_touch_s"], 6) for e in ev] == [1.0, 5.0]
    assert ev[0]["phase"] == "a" and ev[1]["phase"] == "b"
    assert all(e["settle_time_s"] is None and e["bounces"] == 0 for e in ev)


def test_impact_spike_is_in_the_summary_not_only_the_settled_window():
    res = run(resolve(push_scenario(dp=0.6, hold=3.0), engine="reference"), observer=False)
    s = res.summary
    push = next(p for p in s["phases"] if p["name"] == "push")
    log = res.log
    # the peak of the whole phase, from the log directly
    win = (log.t_s >= push["t_start_s"] - 1e-9) & (log.t_s < push["t_end_s"] - 1e-9)
    assert push["f_contact_peak_N"] == log.f_n_N[win].max()
    assert push["f_contact_peak_N"] >= push["f_contact_max_N"]
    assert s["contacts"] and s["contacts"][0]["peak_force_N"] == log.f_n_N.max()


def test_provenance_reruns_the_run_exactly(tmp_path):
    pfile = tmp_path / "plat.yaml"
    pfile.write_text("name: other\nmass: {total_kg: 3.4}\nrotor: {thrust_max_n: 11}\n")
    sets = {"controller.control.K_p.0": 30.0, "phases.push.dp_m": 0.5}
    setup = resolve(push_scenario(hold=2.0), params_file=pfile, sets=sets, engine="reference",
                    seed=3)
    res = run(setup, observer=False)
    prov = json.loads(json.dumps(res.summary["provenance"], allow_nan=False))  # via JSON
    assert prov["overrides"] == sets and prov["seed"] == 3 and prov["engine"] == "reference"
    assert prov["params_file"] == str(pfile.resolve()) and prov["params_file_sha1"]
    assert prov["controller_params"]["control"]["K_p"] == [30.0, 22.0, 80.0]
    assert prov["plant_params"]["control"]["K_p"] == [22.0, 22.0, 80.0]
    assert prov["plant_params"]["inertia"]["model"] == "layout"  # another vehicle
    assert prov["plant_params_hash"] != prov["controller_params_hash"]
    pfile.write_text("name: changed\n")  # the record, not the file, makes the rerun
    again = run(setup_from_provenance(prov), observer=False)
    pd.testing.assert_frame_equal(res.log, again.log, check_exact=True)
