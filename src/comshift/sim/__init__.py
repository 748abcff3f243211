"""Plants (the reference rigid-body model and MuJoCo), sensors, the closed loop and its runs.

The bottom of the layer holds the shared vocabulary (``outcomes``, ``phases``, ``state``,
``log``), then the setup (``setup``), the plants and sensors (``reference``, ``mujoco_plant``,
``sensors``), the loop kernels (``loop``, ``mujoco_loop``), and on top the drivers: one run
(``run``), fleets of vehicles in one kernel (``fleet``) and process-pool batches of runs
(``pool``). See ``docs/develop.md`` for the data flow.
"""
