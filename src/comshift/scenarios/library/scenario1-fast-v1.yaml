name: scenario1-fast-v1
title: "paper Scenario 1, FAST FORM: plate at 10 mm/s, 6 s holds"
description: >-
  FAST FORM of scenario1-v1 (plate at 10 mm/s instead of 1 mm/s, 6 s holds). The paper's Scenario 1: contact at dp = 0.6 m, the plate
  driven to 0.18 m at the lead screw's 1 mm/s while pushing (dynamic CoM), then dp = 0.8, 1.0 and
  1.2 m, each held to settle, then retreat with the plate brought back.
fast: true
seed: 11
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: approach, duration_s: 6.0, mode: navigation, position_m: [0.0, 0.0, 1.0], dp_m: -0.15, ramp_s: 4.0}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: dp_0.6, duration_s: 6.0, mode: interaction, dp_m: 0.6, ramp_s: 2.0}
  - {name: plate_to_0.18, duration_s: 22.0, mode: interaction, plate_target_m: 0.18, plate_speed_m_s: 0.01, settle_s: 19.0}
  - {name: dp_0.8, duration_s: 6.0, mode: interaction, dp_m: 0.8, ramp_s: 1.0}
  - {name: dp_1.0, duration_s: 6.0, mode: interaction, dp_m: 1.0, ramp_s: 1.0}
  - {name: dp_1.2, duration_s: 6.0, mode: interaction, dp_m: 1.2, ramp_s: 1.0}
  - {name: back_to_0.6, duration_s: 4.0, mode: interaction, dp_m: 0.6, ramp_s: 2.0}
  - {name: plate_home, duration_s: 20.0, mode: interaction, plate_target_m: 0.0, plate_speed_m_s: 0.01, settle_s: 19.0}
  - {name: retreat, duration_s: 4.0, mode: interaction, dp_m: -0.15, ramp_s: 2.0}
