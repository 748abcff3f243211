# comshift default platform: the prototype of Hui et al. (3.12 kg H-shaped coaxial octocopter).
# Units are SI and in each field's name or in the schema (`comshift params show` prints both).
# "paper" = stated in the paper; "assumed" = chosen in docs/conventions.md where the paper is silent.
name: hui2024-prototype
gravity_m_s2: 9.81              # paper (as |g|)
mass:
  total_kg: 3.12                # paper
  plate_kg: 0.8775              # assumed: m L / 0.48, from (m/m_S) L = 0.48 m
  com_y_m: 0.0                  # assumed: lateral CoM offset y_c along y_B (0 = symmetric)
geometry:
  arm_x_m: 0.135                # paper: 2L = 0.27 m
  arm_y_m: 0.16                 # assumed: H-frame with 10" props
  frame_length_m: 0.40          # assumed: plate must reach (m/m_S) L = 0.48 m
  plate_length_m: 0.10          # assumed
inertia:
  model: auto                   # auto: the paper's fits for the paper's masses and geometry,
                                #   else layout (computed); fit | rigid_body | layout by name
  ixx_kgm2: 0.0444              # paper
  iyy0_kgm2: 0.0538             # paper
  izz0_kgm2: 0.0795             # paper
  iyy_slope_kg: 0.49            # paper
  izz_slope_kg: 0.52            # paper
  rotor_mass_fraction: 0.5      # assumed (layout): share of m - m_S at the rotors
  core_box_per_frame: [1.848860, 0.814403, 0.988542]  # assumed (layout): fitted to the paper's I0
rotor:
  k_t: 1.2e-5                   # assumed, N/(rad/s)^2: 10" propeller
  k_b: 2.04e-7                  # assumed, N m/(rad/s)^2: k_b/k_t = 0.017 m
  omega_max_rad_s: 1000.0       # assumed: 12 N per rotor
  time_constant_s: 0.03         # assumed
  coaxial_efficiency: 1.0       # assumed nominal; 0.8 is a realistic plant value
tilt:
  min_deg: -90.0                # paper
  max_deg: 90.0                 # paper
  time_constant_s: 0.05         # assumed: Dynamixel-class servo
  rate_limit_rad_s: 5.5         # assumed
plate:
  operational_max_m: 0.18       # paper: tested limit
  speed_m_s: 0.001              # paper
contact:
  stiffness_n_m: 3000.0         # assumed: foam, much stiffer than K_x
  damping_ns_m: 30.0            # assumed
  friction: 0.4                 # assumed
foam:                           # the tip's friction law and contact patch (issue 12)
  friction_model: stick_slip    # assumed: tangential spring anchored where it stuck, slips at mu f_n
  shear_stiffness_n_m: 3000.0   # assumed: foam shear, as stiff as its compression
  shear_damping_ns_m: 30.0      # assumed: about 0.6 of critical on the tip's tangential modes
  patch_span_m: 0.0             # assumed: 0 = a point tip; s > 0: four corners (+-s/2, +-s/2) in (y_B, z_B)
  patch_model: corners          # assumed: corners (+-s/2) or uniform (a uniform pad: Gauss points +-s/(2 sqrt 3))
aero:                           # rotor aerodynamics beyond k_t Omega^2 (issue 12); defaults off
  pair_efficiency: [1.0, 1.0, 1.0, 1.0]   # assumed: lower-rotor thrust x this, pairs (1,6) (2,7) (3,8) (4,5)
  pair_drag_factor: [1.0, 1.0, 1.0, 1.0]  # assumed: lower-rotor drag torque x this, same pairs
  battery_sag_per_s: 0.0        # assumed: thrust ceiling falls by this fraction per second (0 = off)
  battery_sag_floor: 0.7        # assumed: the ceiling never falls below this fraction
vertical:                       # heights along z_B above O_B (issue 12); 0 = the paper's planar model
  com_z_m: 0.0                  # assumed: the CoM at l = 0 (negative: below the rotors)
  rotor_front_z_m: 0.0          # assumed: front rotor centres
  rotor_back_z_m: 0.0           # assumed: back rotors' tilt hinge and centres
  plate_z_m: 0.0                # assumed: the plate's slide
  tip_z_m: 0.0                  # assumed: the alignment-frame tip (contact point, patch centre)
control:
  rate_hz: 250.0                # paper
  K_p: [22.0, 22.0, 80.0]       # paper, N/m
  D: [10.0, 10.0, 45.0]         # paper, N s/m
  c2: 0.8                       # paper
  K_R: [5.0, 5.0, 3.0]          # paper
  K_w: [1.0, 1.4, 0.25]         # paper
  K_I: [0.0, 3.25, 0.5]         # paper
  integral_limit: 0.5           # assumed: anti-windup bound on e_I
  nav_K_p: [8.0, 8.0, 12.0]     # assumed: navigation (PX4-like) position gains, N/m
  nav_K_d: [6.0, 6.0, 8.0]      # assumed, N s/m
  nav_K_i: [1.0, 1.0, 2.0]      # assumed, N/(m s)
  gains: paper                  # paper: the gains above as given | scaled: the paper's gains
                                #   scaled to this vehicle's mass and inertia (comshift.params.gains)
sensors:
  mocap:
    rate_hz: 120.0              # assumed: OptiTrack-class
    pos_noise_m: 0.0005         # assumed
    att_noise_deg: 0.1          # assumed
    latency_s: 0.005            # assumed
    velocity_cutoff_hz: 10.0    # assumed: velocity from differenced mocap, first-order low-pass
  gyro:                         # body rate w_WB_B, noise in rad/s
    rate_hz: 1000.0             # assumed: flight-controller IMU
    noise: 0.003                # assumed
    latency_s: 0.002            # assumed
  rotor_speed:                  # noise in rad/s
    rate_hz: 250.0              # assumed: ESC telemetry
    noise: 5.0                  # assumed
    latency_s: 0.004            # assumed
  tilt_encoder:                 # noise in deg
    rate_hz: 250.0              # assumed
    noise: 0.1                  # assumed
    latency_s: 0.004            # assumed
  plate_encoder:                # noise in m
    rate_hz: 250.0              # assumed
    noise: 0.0001               # assumed
    latency_s: 0.004            # assumed
