name: freeflight-fast-v1
title: "paper free flight, shortened holds"
description: >-
  FAST FORM of freeflight-v1 (shorter holds) for quick runs and tests; the set points are the
  same.
fast: true
seed: 1
wall: {enabled: false}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: hover, duration_s: 2.0, mode: navigation, position_m: [0.0, 0.0, 1.0]}
  - {name: handover, duration_s: 1.0, mode: interaction}
  - {name: x_step, duration_s: 4.0, mode: interaction, position_m: [0.5, 0.0, 1.0]}
  - {name: y_step, duration_s: 4.0, mode: interaction, position_m: [0.5, 0.5, 1.0]}
  - {name: z_step, duration_s: 4.0, mode: interaction, position_m: [0.5, 0.5, 1.5]}
  - {name: return, duration_s: 5.0, mode: interaction, position_m: [0.0, 0.0, 1.0], ramp_s: 3.0}
  - {name: pitch_10deg, duration_s: 4.0, mode: interaction, pitch_deg: 10.0, ramp_s: 1.0}
  - {name: pitch_0, duration_s: 3.0, mode: interaction, pitch_deg: 0.0, ramp_s: 1.0}
  - {name: yaw_30deg, duration_s: 5.0, mode: interaction, yaw_deg: 30.0, ramp_s: 2.0}
  - {name: yaw_0, duration_s: 5.0, mode: interaction, yaw_deg: 0.0, ramp_s: 2.0}
