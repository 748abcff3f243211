"""Fleet variations on MuJoCo: the perturbed friction reaches every foam carrier of a patch."""

from __future__ import annotations

import numpy as np
import pytest

from comshift.sim.fleet import Fleet, friction_geoms, perturbed_setup, variations
from comshift.sim.log import LOG
from comshift.sim.mujoco_model import tip_names
from comshift.sim.run import pack_vehicle
from comshift.sim.setup import resolve
from conftest import push_scenario


@pytest.mark.parametrize("span", [0.0, 0.2])
def test_perturbed_friction_is_on_every_tip_geom_as_in_the_vehicle_built_alone(span):
    """Fleet.perturbed writes one friction per simulation on the shared model; the vehicle
    built from :func:`perturbed_setup` compiles its own MJCF with that friction: the two
    models must agree on the tip and every patch corner (MuJoCo's contact takes the larger
    friction of the two geoms, so one corner left nominal would keep the nominal friction)."""
    setup = resolve(push_scenario(hold=2.0), engine="mujoco",
                    sets={"params.foam.patch_span_m": span})
    n = 3
    fleet = Fleet.perturbed(setup, n, seed=7, spread=0.3)
    batch = fleet.mujoco_batch(np.zeros((n, 1, LOG.size)))
    got = batch.batch.expanded("geom_friction")
    model = fleet.base.plant.model
    names = tip_names(4 if span else 1)
    ids = friction_geoms(model, len(names))
    assert sorted(ids) == sorted([model.geom(nm).id for nm in [*names, "wall"]])
    var = variations(n, seed=7, spread=0.3)
    assert np.ptp(var["friction"]) > 0.05  # the vehicles differ
    for i in range(n):
        alone = pack_vehicle(perturbed_setup(setup, i, var), record=False).plant.model
        for nm in [*names, "wall"]:
            g = model.geom(nm).id
            assert got[i, g, 0] == pytest.approx(alone.geom_friction[alone.geom(nm).id, 0],
                                                 rel=1e-9), nm  # MJCF: 10 digits
