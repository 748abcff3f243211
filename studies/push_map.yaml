# The paper's central map for its platform (default parameters): steady push force and outcome over
# plate position l and push depth dp, one MuJoCo run per cell of the push_map scenario.
#   comshift sweep --study studies/push_map.yaml --out runs/push_map
title: "push map, paper platform (default parameters, MuJoCo)"
description: >-
  Plate position 0..0.18 m (7 values) x push depth 0.2..1.2 m (11 values) on the bundled
  push_map scenario: contact at dp 0.4 m, plate driven to l at 10 mm/s, then dp held for 10 s;
  the steady force is the mean over the last 5 s.
scenario: push_map
engine: mujoco
vary: ["plate=0:0.18:7", "dp=0.2:1.2:11"]
seeds: 1
plot: {x: plate, y: dp, line: dp}
