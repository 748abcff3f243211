# The fault matrix of issue 13: every fault at the worst moments of the paper's Scenario 1 (its
# fast form: the same pushes and plate travel, shorter holds), on MuJoCo.
#   comshift faults studies/faults.yaml --out runs/faults
title: "fault matrix, paper Scenario 1 (fast form), MuJoCo"
description: >-
  Each fault starts at one of three moments: just after contact (0.5 s after the first contact
  of the fault-free run, found from its log), while the plate moves (5 s into its travel to 0.18 m) and at the full push
  (3 s into dp 1.2 m). Transient faults last as given; the others last to the end of the run.
scenario: scenario1-fast-v1
engine: mujoco
seed: 0
moments:
  contact: {after_contact_s: 0.5}
  plate_moving: {phase: plate_to_0.18, after_s: 5.0}
  full_push: {phase: dp_1.2, after_s: 3.0}
faults:
  - {kind: rotor, rotor: 3, scale: 0.0}          # a back rotor lost
  - {kind: rotor, rotor: 1, scale: 0.0}          # a front rotor lost
  - {kind: rotor, rotor: 1, scale: 0.5}          # a front rotor at half thrust
  - {kind: mocap_dropout, duration_s: 0.5}
  - {kind: mocap_freeze, duration_s: 0.5}
  - {kind: mocap_latency, extra_s: 0.1, duration_s: 2.0}
  - {kind: gyro_bias, bias_rad_s: [0.0, 0.0, 0.2]}
  - {kind: wall, action: remove}
  - {kind: wall, action: move, dx_m: 0.2}
  - {kind: wall, action: slippery, friction: 0.05}
  - {kind: plate_stall}
  - {kind: tilt_stall}
  - {kind: battery_sag, per_s: 0.05, floor: 0.4}
  - {kind: force, f_W_N: [0.0, 10.0, 0.0], duration_s: 0.5}        # a sideways gust
  - {kind: force, f_W_N: [-10.0, 0.0, 0.0], at: tip, duration_s: 0.5}  # a pull on the frame
