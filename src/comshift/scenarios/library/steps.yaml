name: steps
title: "free flight: x, y, z steps, then pitch and yaw set points"
description: >-
  Free flight with the paper's cascade controller: x, y, z position steps of 0.5 m, back, then pitch
  and yaw set points while hovering (pitch is independent of x with the tilting back rotors).
seed: 0
wall: {enabled: false}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: hover, duration_s: 3.0, mode: navigation, position_m: [0.0, 0.0, 1.0]}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: step_x, duration_s: 6.0, mode: interaction, position_m: [0.5, 0.0, 1.0]}
  - {name: step_y, duration_s: 6.0, mode: interaction, position_m: [0.5, 0.5, 1.0]}
  - {name: step_z, duration_s: 6.0, mode: interaction, position_m: [0.5, 0.5, 1.5]}
  - {name: back, duration_s: 6.0, mode: interaction, position_m: [0.0, 0.0, 1.0], ramp_s: 3.0}
  - {name: pitch, duration_s: 6.0, mode: interaction, pitch_deg: 10.0, ramp_s: 1.0}
  - {name: pitch_back, duration_s: 4.0, mode: interaction, pitch_deg: 0.0, ramp_s: 1.0}
  - {name: yaw, duration_s: 10.0, mode: interaction, yaw_deg: 30.0, ramp_s: 3.0}
  - {name: yaw_back, duration_s: 8.0, mode: interaction, yaw_deg: 0.0, ramp_s: 3.0}
