name: hover
title: "hover at 1 m: navigation mode, then interaction mode"
description: Hover in free flight at 1 m, navigation mode then the paper's interaction-mode controller.
seed: 0
wall: {enabled: false}
initial: {p_WB_m: [0.0, 0.0, 1.0]}
phases:
  - {name: hover_nav, duration_s: 5.0, mode: navigation, position_m: [0.0, 0.0, 1.0]}
  - {name: hover_int, duration_s: 5.0, mode: interaction}
