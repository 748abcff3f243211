name: push_map
title: "map cell: push at dp 0.4 m, plate to l at 10 mm/s, then hold the swept dp"
description: >-
  One cell of the push map (comshift sweep): approach the wall, make contact at a moderate dp = 0.4 m,
  drive the plate to its target (phase 'plate', phases.3.plate_target_m, at 10 mm/s, ten times the
  paper's lead-screw speed, so 0.18 m takes 18 s), then ramp to the swept push depth and hold it
  (phase 'hold', phases.4.dp_m); the steady push force is the mean over the last 5 s of 'hold'.
  Defaults are the paper's scenario 1 end point (plate 0.18 m, dp 1.2 m). Aliases for
  comshift sweep: plate=... and dp=... .
seed: 0
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.3, 0.0, 1.0]}
phases:
  - {name: approach, duration_s: 3.0, mode: navigation, dp_m: -0.1, position_m: [0.3, 0.0, 1.0], ramp_s: 2.0}
  - {name: handover, duration_s: 1.0, mode: interaction}
  - {name: contact, duration_s: 4.0, mode: interaction, dp_m: 0.4, ramp_s: 1.5}
  - {name: plate, duration_s: 20.0, mode: interaction, plate_target_m: 0.18, plate_speed_m_s: 0.01, settle_s: 19.0}
  - {name: hold, duration_s: 10.0, mode: interaction, dp_m: 1.2, ramp_s: 2.0, settle_s: 5.0}
