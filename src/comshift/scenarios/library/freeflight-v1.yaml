name: freeflight-v1
title: "paper free flight: x, y, z set points, then pitch and yaw set points while hovering"
description: >-
  The paper's free-flight tests (figures real_tests_lin and real_tests_att) with the cascade
  controller of Sec. IV: position set points in x, y and z, then pitch and yaw set points while
  hovering. The paper gives no magnitudes; 0.5 m steps and 10 deg / 30 deg attitude set points are
  used.
seed: 1
wall: {enabled: false}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: hover, duration_s: 3.0, mode: navigation, position_m: [0.0, 0.0, 1.0]}
  - {name: handover, duration_s: 2.0, mode: interaction}
  - {name: x_step, duration_s: 8.0, mode: interaction, position_m: [0.5, 0.0, 1.0]}
  - {name: y_step, duration_s: 8.0, mode: interaction, position_m: [0.5, 0.5, 1.0]}
  - {name: z_step, duration_s: 8.0, mode: interaction, position_m: [0.5, 0.5, 1.5]}
  - {name: return, duration_s: 8.0, mode: interaction, position_m: [0.0, 0.0, 1.0], ramp_s: 3.0}
  - {name: pitch_10deg, duration_s: 8.0, mode: interaction, pitch_deg: 10.0, ramp_s: 1.0}
  - {name: pitch_0, duration_s: 6.0, mode: interaction, pitch_deg: 0.0, ramp_s: 1.0}
  - {name: yaw_30deg, duration_s: 10.0, mode: interaction, yaw_deg: 30.0, ramp_s: 3.0}
  - {name: yaw_0, duration_s: 10.0, mode: interaction, yaw_deg: 0.0, ramp_s: 3.0}
