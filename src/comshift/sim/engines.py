"""The physics engines a run can use (a module without imports, for the command line)."""

#: The engines; the first is the default.
ENGINES = ("mujoco", "reference")
