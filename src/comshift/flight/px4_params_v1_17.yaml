# The PX4 parameters `comshift px4-config` writes, with the type and range of each as PX4 defines
# them (names, types, ranges and enum values are facts read from PX4-Autopilot's parameter
# definitions; no PX4 text is copied). `comshift.flight.px4_config` refuses to write a name that is
# not here or a value outside its range, and tests/test_flight_px4_config.py holds every name the
# command writes against this list.
#
# Pinned release: PX4 v1.17.0 (PX4-Autopilot a64536802b5a5b6ba8fe6ef1b7dcb6a54a0a99ea, the commit
# px4_msgs' tag v1.17.0 was synchronised with; see comshift.flight.px4_msgs). PX4-Autopilot could
# not be checked out here (about 1 GB), and the stored index of its files did not hold them at that
# exact commit. Each source below names the commit whose stored version was read and why that
# version speaks for 1.17; every name and range used was also found unchanged in an older stored
# version (`also_in`), so the definitions hold across the 1.17 line, not only at one commit.
#
# Every file below is in the repository PX4/PX4-Autopilot (github.com/PX4/PX4-Autopilot), read through
# the stored index of its files at the commit named. Re-read for this file: control_allocator's
# module.yaml at both commits, commander_params.yaml, motor_params.yaml, output_functions.yaml,
# pwm_out's module.yaml, dds_topics.yaml, and the allocation and output code under `allocation`;
# every name, type, range and enum value below equals what those files define.
#
# Instance numbering follows Tools/module_config/generate_params.py (read at
# 0a18d30c0f3dedba30dec2c32789693baa64e99f): a module.yaml parameter with `num_instances` is
# numbered from `instance_start`, default 0 (CA_ROTOR0_PX .. CA_ROTOR11_PX); an output group's
# `<prefix>_FUNC${i}` from its `instance_start`, default 1 (PWM_MAIN_FUNC1 ...).

release: v1.17.0
release_commit: a64536802b5a5b6ba8fe6ef1b7dcb6a54a0a99ea
repo: PX4/PX4-Autopilot

sources:
  control_allocator:
    path: src/modules/control_allocator/module.yaml
    commit: f2c664d5680e6ae2da42083a126d02004be0b539
    why: >-
      a recent version: 12 motors, CA_AIRFRAME up to 15 (Rover (Mecanum), Spacecraft 2D/3D: the
      spacecraft allocation 1.17's release notes name); the names and ranges below are identical in
      the older stored version
    also_in: 00f285ea45e2318a4e9e7e8d8f29184a4ff7beea (8 motors, CA_AIRFRAME 0..9)
  commander:
    path: src/modules/commander/commander_params.yaml
    commit: 00fdcaa3c7700c3c36631bc1a5f963b6c3b3276f
    why: >-
      a 1.17-line version: it has the Altitude Cruise mode (COM_FLTMODE_BOOT 8, COM_RCL_EXCEPT
      bit 4) and no COM_RC_ARM_HYST, both changes of v1.17 (release notes, PX4-Autopilot#25999)
    also_in: commander_params.c of the v1.12/v1.13 era (COM_OF_LOSS_T, COM_OBL_RC_ACT)
  mixer_module:
    path: src/lib/mixer_module/motor_params.yaml
    commit: 4f0eb72b32a99129ef5a9ddb18e4606d4fa49092
    why: >-
      THR_MDL_FAC lives in the output library (mixer_module), not in control_allocator; it is
      applied to ActuatorMotors on the way to the outputs (functions/FunctionMotors.hpp read at
      2a26f9a61f2ddf81a21317200da688f61397bde4: rel_thrust = f x^2 + (1 - f) x is inverted),
      so direct actuator commands from offboard pass through it too
  output_functions:
    path: src/lib/mixer_module/output_functions.yaml
    commit: 0b0b7b4dea26e7f26397c8cfa4cd74d793d8b351
    why: >-
      Motor functions start at 101 (12 of them), Servo at 201; the v1.17.0 messages themselves
      (tests/data/px4_msgs/release-1.17: ActuatorMotors ACTUATOR_FUNCTION_MOTOR1 = 101,
      NUM_CONTROLS 12; ActuatorServos NUM_CONTROLS 8) bound what comshift uses to Motor 1..12
      and Servo 1..8
  pwm_out:
    path: src/drivers/pwm_out/module.yaml
    commit: 0085a03d407db7a2b69eed70c03f9a710f91aa97
    why: >-
      a 1.17-line version (its standard params have `center`, the PWM_*_CENTER of v1.17,
      PX4-Autopilot#25897); the output group's param_prefix is PWM_MAIN or PWM_AUX (the latter on
      boards with an IO processor, whose own outputs are then PWM_MAIN), and its FUNC parameters are
      <prefix>_FUNC1 .. <prefix>_FUNC<n>, n the board's output count
  dds_topics:
    path: src/modules/uxrce_dds_client/dds_topics.yaml
    commit: 00743c6306f23163572e51338abdf75ca785a711
    why: >-
      the version comshift.flight.px4_msgs was written from (a 1.17-line file with the topics 1.17
      added); publications are `- topic: /fmu/out/<name>` / `type: px4_msgs::msg::<Type>` /
      optional `rate_limit: <Hz>.`; esc_status is not among them
  dds_generator:
    path: src/modules/uxrce_dds_client/generate_dds_topics.py
    commit: 014866564299bf6818138f8591403a208571f100
    why: >-
      how an entry is read: the keys topic, type, optional rate_limit (a number of Hz) and
      instance; the uORB topic is the last component of `topic` (ORB_ID(esc_status)), the header
      the snake case of the type's last component (esc_status), the DDS type
      px4_msgs::msg::dds_::EscStatus_; a rate_limit N > 0 becomes a publication interval of
      round(1000 / N) ms (100 Hz: 10 ms)

# The allocation and output code the effectiveness formulas and the choices above were read from
# (not parameter definitions; the module docstring of comshift.flight.px4_config cites them).
allocation:
  mc_tilt:
    path: src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessMCTilt.cpp
    commit: 1bbd11683f715ebce43c377e0c8628d783ba5b04
    also_in: 9670c0dc59c66cc62fd02e3a4753ad7091cbf3cf
    facts: >-
      CA_AIRFRAME 8 builds its rotors with AxisConfiguration::FixedUpwards and tilt support: the
      axes are (0, 0, -1) whatever CA_ROTOR<k>_A* say, and are never re-tilted; yaw by
      differential thrust is enabled unless a tilt has yaw control (CA_SV_TL<n>_CT 1 or 3); the
      tilt servos get the offset -1 - 2 MINA / (MAXA - MINA), the command of the angle 0
  rotors:
    path: src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp
    commit: 03815cac1b8faa909f217692f8112d7107909535
    facts: >-
      column of rotor k: thrust = CT a, moment = CT p x a - CT KM a (a normalised, rotors with
      |CT| < FLT_EPSILON left zero); CA_ROTOR<k>_TILT n is tilt index n - 1; a tilted axis is
      Dcm(Euler(0, -angle, direction)) (0, 0, -1), the angle lerp(MINA, MAXA, (u + 1) / 2)
      (used by the tiltrotor allocation: it fixes what MINA, MAXA and TD mean)
  tilts:
    path: src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessTilts.cpp
    commit: 25ed6b67fb1174d88b4834076ec812c3fabd139d
    facts: >-
      reads CA_SV_TL<n>_CT, _MINA, _MAXA (deg, converted to rad), _TD for n < CA_SV_TL_COUNT;
      with control Yaw the torque sign comes from the bound rotors' y positions (rotors on both
      sides, as the four back rotors here, give no usable yaw), with None no torque at all
  motor_outputs:
    path: src/lib/mixer_module/functions/FunctionMotors.hpp
    commit: 2a26f9a61f2ddf81a21317200da688f61397bde4
    facts: >-
      every ActuatorMotors value x > FLT_EPSILON becomes -b / (2 f) + sqrt(b^2 / (4 f^2) + x / f),
      b = 1 - f, f = THR_MDL_FAC (when 0 < f <= 1), before the [0, 1] -> [-1, 1] remap

# name: ${i} marks the instance number; instances [first, last].
# type: int32 (enums and integers: MAV_PARAM_TYPE 6) or float (MAV_PARAM_TYPE 9).
# values: the enum's values where PX4 lists them (a value outside is refused).
parameters:
  CA_AIRFRAME: {type: int32, min: 0, max: 15, source: control_allocator,
                meaning: "8 = Multirotor with Tilt"}
  CA_ROTOR_COUNT: {type: int32, min: 0, max: 12, source: control_allocator}
  CA_ROTOR${i}_PX: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_PY: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_PZ: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_AX: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_AY: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_AZ: {type: float, min: -100, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_CT: {type: float, min: 0, max: 100, instances: [0, 11], source: control_allocator}
  CA_ROTOR${i}_KM: {type: float, min: -1, max: 1, instances: [0, 11], source: control_allocator,
                    meaning: "torque = KM thrust; > 0 for a rotor turning CCW seen from above"}
  CA_ROTOR${i}_TILT: {type: int32, min: 0, max: 4, instances: [0, 11], source: control_allocator,
                      meaning: "0 = None, n = tilt servo n (CA_SV_TL<n-1>_*)"}
  CA_SV_TL_COUNT: {type: int32, min: 0, max: 4, source: control_allocator}
  CA_SV_TL${i}_CT: {type: int32, min: 0, max: 3, instances: [0, 3], source: control_allocator,
                    meaning: "0 = None, 1 = Yaw (the default), 2 = Pitch, 3 = Yaw and Pitch"}
  CA_SV_TL${i}_MINA: {type: float, min: -90, max: 90, instances: [0, 3], source: control_allocator}
  CA_SV_TL${i}_MAXA: {type: float, min: -90, max: 90, instances: [0, 3], source: control_allocator}
  CA_SV_TL${i}_TD: {type: int32, min: 0, max: 359, instances: [0, 3], source: control_allocator,
                    meaning: "0 = towards front (+x at the maximum angle), 90 = towards right"}
  THR_MDL_FAC: {type: float, min: 0, max: 1, source: mixer_module}
  COM_OF_LOSS_T: {type: float, min: 0, max: 60, source: commander}
  COM_OBL_RC_ACT: {type: int32, min: 0, max: 7, source: commander,
                   meaning: "0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm"}
  PWM_MAIN_FUNC${i}: {type: int32, instances: [1, 16], source: pwm_out,
                      values: [0, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112,
                               201, 202, 203, 204, 205, 206, 207, 208],
                      meaning: "0 Disabled, 101.. Motor 1.., 201.. Servo 1.. (the ones comshift uses)"}
  PWM_AUX_FUNC${i}: {type: int32, instances: [1, 16], source: pwm_out,
                     values: [0, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112,
                              201, 202, 203, 204, 205, 206, 207, 208],
                     meaning: "as PWM_MAIN_FUNC"}

# The one topic entry comshift adds to dds_topics.yaml (publications), in the file's own format.
dds_topics:
  esc_status: {topic: /fmu/out/esc_status, type: "px4_msgs::msg::EscStatus", rate_limit: 100}
