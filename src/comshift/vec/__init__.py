"""Compiled and batched forms of the controller, the plants, the sensors and the closed loop.

The plain implementations (:mod:`comshift.control`, :mod:`comshift.sim`) are the reference; the
kernels here evaluate the same expressions in the same order and are tested equal to them
(``tests/test_fast_paths.py``, ``tests/test_vec.py``). They work on packed float64 rows, one per
vehicle, so that one kernel call advances one vehicle or N of them, each with its own parameters
and noise seed:

* :mod:`comshift.vec.control`: :meth:`comshift.control.Controller.step` (``"pinv"`` allocator);
* :mod:`comshift.vec.plant`, :mod:`comshift.vec.sensors`: the old names of the reference plant's
  and the sensors' kernels, which are written once in :mod:`comshift.sim.reference` and
  :mod:`comshift.sim.sensors`;
* :mod:`comshift.vec.loop`: the closed loop of :func:`comshift.sim.runner.run` (phases, sensors,
  controller, plant, log row, outcome monitor) on the reference plant;
* :mod:`comshift.vec.mj`: the same loop on MuJoCo (``mj_step`` called from the kernel);
* :mod:`comshift.vec.run`: the runner's fast loop (packs a run, returns the runner's result);
* :mod:`comshift.vec.batch`: N closed loops at once (:class:`~comshift.vec.batch.BatchRun`).

Kernels are compiled by Numba on first use and cached on disk (see :mod:`comshift.vec._jit`).
Importing :mod:`comshift.vec` itself does not import Numba.
"""
