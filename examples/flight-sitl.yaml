# Flight configuration for rehearsing: `comshift sitl PLAN --plate-link /tmp/comshift-plate
# --config examples/flight-sitl.yaml` and `comshift fly PLAN --arm --config
# examples/flight-sitl.yaml` (see the README, "Fly it"). Every key is optional but plate.port;
# `comshift fly --print-config` lists every key with its default, unit, range and meaning.
namespace: ""              # DDS topics rt/fmu/...
rate_hz: 250
odometry_hz: 250           # the SITL's vehicle_odometry rate: the control rate, so the node cycles
                           # on each sample (PX4's stock dds_topics.yaml: 100 Hz, the node's clock)
realtime_priority: 0       # 1..98: SCHED_FIFO for fly and sitl while they fly (root/CAP_SYS_NICE)
wait_for_vehicle_s: 20.0   # the SITL vehicle loads its kernels first
motors:
  index: [0, 1, 2, 3, 4, 5, 6, 7]  # PX4 motor output of paper rotor 1..8
  thrust_model: normalized_thrust
servo: {index: 0, tilt_min_deg: -90, tilt_max_deg: 90}
plate:                     # the plate's Dynamixel servo (here: the SITL vehicle's emulator)
  port: /tmp/comshift-plate
  speed_m_s: 0.02          # at least the plan's plate speed (the fast forms: 0.01 m/s)
  pitch_m_per_rev: 0.008
supervisor:
  odometry_timeout_s: 0.1
