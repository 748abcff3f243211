# Robustness of the push map: in each cell, 20 runs with wall friction, per-rotor thrust limit and
# motion-capture latency drawn at random (seeded; replicate r draws the same values in every
# cell), reported as the success rate (stable runs / runs) per cell.
#   comshift sweep --study studies/push_map_robust.yaml --out runs/push_map_robust
title: "push map under uncertainty: friction, thrust limit, latency drawn (MuJoCo)"
scenario: push_map
engine: mujoco
vary: ["plate=0:0.18:7", "dp=0.2:1.2:11"]
draw:
  - "friction=uniform:0.2:0.8"       # foam on a wall; default 0.4
  - "thrust_max=uniform:6:12"        # N per rotor; default 12 N, the paper's results imply ~7 N
  - "latency=uniform:0.005:0.04"     # motion-capture latency, s; default 5 ms
seeds: 20
draw_seed: 0
plot: {x: plate, y: dp, line: dp}
