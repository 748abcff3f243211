name: push_map_fast
title: "push_map, shortened: plate at 50 mm/s, 3 s hold (tests and quick looks)"
description: >-
  The push_map cell in a shortened form for tests and quick looks: the same phases and keys
  (phases.3.plate_target_m, phases.4.dp_m), the plate driven at 50 mm/s and each phase cut short, so
  the steady figures are less settled than push_map's.
fast: true
seed: 0
wall: {enabled: true, x_m: 1.0}
initial: {p_WB_m: [0.3, 0.0, 1.0]}
phases:
  - {name: approach, duration_s: 2.0, mode: navigation, dp_m: -0.1, position_m: [0.3, 0.0, 1.0], ramp_s: 1.5}
  - {name: handover, duration_s: 0.5, mode: interaction}
  - {name: contact, duration_s: 2.0, mode: interaction, dp_m: 0.4, ramp_s: 1.0}
  - {name: plate, duration_s: 4.0, mode: interaction, plate_target_m: 0.18, plate_speed_m_s: 0.05, settle_s: 3.7}
  - {name: hold, duration_s: 3.0, mode: interaction, dp_m: 1.2, ramp_s: 1.0, settle_s: 2.0}
