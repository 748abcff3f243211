name: sensitivity-v1
title: "one push at dp 0.8 m with the plate held at initial.plate_l_m (for reruns and sweeps)"
description: >-
  Approach, contact at dp = 0.6 m, then push at dp = 0.8 m with the plate held where it started
  (set initial.plate_l_m: 0 for Scenario 2's fixed CoM, 0.18 for Scenario 1's displaced CoM).
  Used by the reproduction report's sensitivity reruns.
seed: 21
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.0, 0.0, 1.0], plate_l_m: 0.0}
phases:
  - {name: approach, duration_s: 6.0, mode: navigation, position_m: [0.0, 0.0, 1.0], dp_m: -0.15, ramp_s: 4.0}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: contact, duration_s: 4.0, mode: interaction, dp_m: 0.6, ramp_s: 2.0}
  - {name: push, duration_s: 10.0, mode: interaction, dp_m: 0.8, ramp_s: 1.0}
