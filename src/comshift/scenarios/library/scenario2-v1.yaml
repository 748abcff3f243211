name: scenario2-v1
title: "paper Scenario 2: plate fixed at 0, dp 0.2/0.6/0.8 m"
description: >-
  The paper's Scenario 2 (Sec. V-D, figure reaction, dashed): the CoM stays at the centre of
  geometry (plate fixed at l = 0) while pushing at dp = 0.2, 0.6 and 0.8 m, then retreat.
seed: 12
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: approach, duration_s: 6.0, mode: navigation, position_m: [0.0, 0.0, 1.0], dp_m: -0.15, ramp_s: 4.0}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: dp_0.2, duration_s: 10.0, mode: interaction, dp_m: 0.2, ramp_s: 2.0}
  - {name: dp_0.6, duration_s: 10.0, mode: interaction, dp_m: 0.6, ramp_s: 1.0}
  - {name: dp_0.8, duration_s: 10.0, mode: interaction, dp_m: 0.8, ramp_s: 1.0}
  - {name: retreat, duration_s: 4.0, mode: interaction, dp_m: -0.15, ramp_s: 2.0}
