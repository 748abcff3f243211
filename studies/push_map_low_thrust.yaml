# The same map with a 7 N per-rotor thrust limit (default: 12 N). The paper's results bracket its
# platform's usable thrust: 28 N held at l = 0.18 m needs about 7.4 N per back rotor by the planar
# analysis (T2 >= sqrt(28^2 + (m g r_l)^2)), and the risky push at dp = 0.8 m with l = 0 points to
# about 6.3 N. With 7 N the rotor limit binds inside the dp range, so the CoM's effect shows.
#   comshift sweep --study studies/push_map_low_thrust.yaml --out runs/push_map_low_thrust
title: "push map, thrust limit 7 N per rotor (MuJoCo)"
scenario: push_map
engine: mujoco
vary: ["plate=0:0.18:7", "dp=0.2:1.2:11"]
set: ["thrust_max=7"]
seeds: 1
plot: {x: plate, y: dp, line: dp}
