"""Stand-ins for hardware, for tests and rehearsals (not flown): nothing here runs on a vehicle.

- :mod:`comshift.testing.dxl_emulator`: a Dynamixel Protocol 2.0 servo emulated on a
  pseudo-terminal (the plate servo for ``comshift sitl --plate-link`` and the plate tests).
- :mod:`comshift.testing.local`: the node's link and the SITL vehicle's bus in one process, no
  DDS (the lock-step flight tests).
"""
