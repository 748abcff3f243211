"""The flight runtime: comshift's controller on a vehicle through PX4's uXRCE-DDS bridge.

Modules (none imported here, so ``import comshift.flight`` needs no optional dependency):

- :mod:`comshift.flight.frames`: PX4's frames (world NED, body FRD) <-> comshift's (W, B FLU);
  numpy only.
- :mod:`comshift.flight.px4_msgs`: the PX4 message types as Cyclone DDS IDL structs, byte for byte
  as PX4's bridge and ROS 2 put them on the wire, and the table of topics (needs ``cyclonedds``,
  the ``comshift[flight]`` extra).
- :mod:`comshift.flight.dds`: the Cyclone DDS domain, participant and QoS the runtime uses.
- :mod:`comshift.flight.link`: the DDS link of the node to PX4, and of the SITL vehicle.
- :mod:`comshift.flight.node`: the real-time control node (``comshift fly``).
- :mod:`comshift.flight.supervisor`: mode switching and every failsafe, stepped per period
  (:mod:`comshift.monitor.supervisor`, re-exported).
- :mod:`comshift.flight.plate`: the plate's Dynamixel servo (Protocol 2.0 through
  ``dynamixel-sdk``; its emulator for tests and rehearsals is :mod:`comshift.testing`).
- :mod:`comshift.flight.sitl`: the software-in-the-loop vehicle (``comshift sitl``).
- :mod:`comshift.flight.config`: the flight configuration and the actuator maps.
"""
