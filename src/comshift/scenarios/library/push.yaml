name: push
title: "push at dp = 0.2/0.4/0.6 m, plate to 0.18 m at 5 mm/s, retreat"
description: >-
  Approach a vertical wall, push with the alignment frame at dp = 0.2, 0.4, 0.6 m, move the plate to
  0.18 m while pushing at 0.6 m (at 5 mm/s, five times the paper's lead-screw speed, to keep the run
  short), bring it back, retreat.
seed: 0
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: approach, duration_s: 6.0, mode: navigation, dp_m: -0.15, position_m: [0.0, 0.0, 1.0], ramp_s: 4.0}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: dp_0.2, duration_s: 8.0, mode: interaction, dp_m: 0.2, ramp_s: 2.0}
  - {name: dp_0.4, duration_s: 8.0, mode: interaction, dp_m: 0.4, ramp_s: 1.0}
  - {name: dp_0.6, duration_s: 8.0, mode: interaction, dp_m: 0.6, ramp_s: 1.0}
  - {name: plate_forward, duration_s: 44.0, mode: interaction, plate_target_m: 0.18, plate_speed_m_s: 0.005, settle_s: 38.0}
  - {name: plate_back, duration_s: 40.0, mode: interaction, plate_target_m: 0.0, plate_speed_m_s: 0.005, settle_s: 38.0}
  - {name: retreat, duration_s: 4.0, mode: interaction, dp_m: -0.15, ramp_s: 2.0}
  - {name: navigate, duration_s: 4.0, mode: navigation}
