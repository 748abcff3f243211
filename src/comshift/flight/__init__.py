"""The flight runtime: comshift's controller on a vehicle through PX4's uXRCE-DDS bridge.

Modules (none imported here, so ``import comshift.flight`` needs no optional dependency):

- :mod:`comshift.flight.frames`: PX4's frames (world NED, body FRD) <-> comshift's (W, B FLU);
  numpy only.
- :mod:`comshift.flight.px4_msgs`: the PX4 message types as Cyclone DDS IDL structs, byte for byte
  as PX4's bridge and ROS 2 put them on the wire, and the table of topics (needs ``cyclonedds``,
  the ``comshift[flight]`` extra).
- :mod:`comshift.flight.dds`: the Cyclone DDS domain, participant and QoS the runtime uses.
"""
