"""The cascade controller of the paper (INTERACTION) plus a free-flight mode (NAVIGATION).

:class:`Controller` is a thin stateful wrapper: it owns the packed rows of
:mod:`comshift.control.law` (configuration, state, estimate, reference, output) and calls
:func:`comshift.control.law.ctrl_step`, the one implementation of the law that the closed-loop
simulation, the fleets and a flight node also run. See that module for the equations, the mode
switch and the anti-windup.

The controller is a discrete-time system: integrators and rate limits advance by ``dt`` per call;
``t`` is only recorded. It never imports MuJoCo and never reads the parameter object after
construction.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from comshift.control import law
from comshift.control.allocation import ALLOCATORS, AllocatorName, bounded_lambda
from comshift.control.types import (
    ESTIMATE,
    OUTPUT,
    REFERENCE,
    Command,
    Diagnostics,
    Estimate,
    Mode,
    Reference,
    pack_estimate,
    pack_reference,
)
from comshift.errors import ComshiftInputError, PluginError
from comshift.model.wrench import WrenchMap
from comshift.params import PlatformParams
from comshift.text import printable

_OUT_SIZE = OUTPUT.size
_OMEGA = OUTPUT.slice("omega")
_TILT, _PLATE, _MODE = law.O.tilt_cmd, law.O.plate_cmd, law.RF.mode


#: Longest mode-switch blend [s] (a time constant longer than any phase is no blend).
MAX_BLEND_S = 100.0


class Controller:
    """Interaction and navigation controller of the aerial manipulator.

    Args:
        params: platform parameters; the controller keeps its own copy and reads it only here.
        allocator: ``"pinv"`` (the paper's pseudo-inverse, clipped) or ``"bounded"``
            (box-constrained least squares, erratum 6).
        plate_requires_contact: move the plate only while ``Estimate.in_contact`` is True.
        blend_time_s: time constant of the bumpless mode-switch blend [s]; 0 switches hard.

    Attributes:
        params: the controller's copy of the parameters.
        dt: control period 1 / control.rate_hz [s].
        config: (law.CONFIG.size,) the configuration row.
        state: (law.STATE.size,) the state row (updated by every step).

    Raises:
        ComshiftInputError: (a ``ValueError``) params that are not :class:`PlatformParams`, an
            unknown allocator, a blend time outside [0, :data:`MAX_BLEND_S`].
    """

    def __init__(
        self,
        params: PlatformParams,
        *,
        allocator: AllocatorName = "pinv",
        plate_requires_contact: bool = True,
        blend_time_s: float = 0.25,
    ) -> None:
        if not isinstance(params, PlatformParams):
            raise ComshiftInputError(f"Controller: params must be PlatformParams "
                                     f"(comshift.load_params), not a {type(params).__name__}")
        if not isinstance(allocator, str) or allocator not in ALLOCATORS:
            raise ComshiftInputError(f"Controller: allocator = {printable(repr(allocator))}: "
                                     f"must be one of {', '.join(ALLOCATORS)}")
        if not isinstance(plate_requires_contact, bool | np.bool_):
            raise ComshiftInputError(f"Controller: plate_requires_contact = "
                                     f"{printable(repr(plate_requires_contact))}: must be True "
                                     "or False")
        if (isinstance(blend_time_s, bool) or not isinstance(blend_time_s, int | float)
                or not 0.0 <= blend_time_s <= MAX_BLEND_S):
            raise ComshiftInputError(f"Controller: blend_time_s = "
                                     f"{printable(repr(blend_time_s))}: must be a finite number "
                                     f"in [0, {MAX_BLEND_S:g}] s")
        self.params = params.model_copy(deep=True)
        self.dt = 1.0 / self.params.control.rate_hz
        self.allocator_name: AllocatorName = allocator
        self.config = law.config(self.params, bounded=allocator == "bounded",
                                 plate_requires_contact=plate_requires_contact,
                                 blend_time_s=blend_time_s)
        self.state = law.STATE.zeros()
        self._est = ESTIMATE.zeros()
        self._ref = REFERENCE.zeros()
        self._wmap = WrenchMap(self.params) if allocator == "bounded" else None
        self.reset()

    @property
    def mode(self) -> Mode:
        """The mode of the last step (or the one set by :meth:`reset`)."""
        return Mode.INTERACTION if self.state[law.S.mode] else Mode.NAVIGATION

    def reset(self, est: Estimate | None = None, mode: Mode = Mode.NAVIGATION) -> None:
        """Clear the integrators and the switch blend; start in ``mode``.

        Args:
            est: current estimate; the plate command starts at its (clamped) plate position.
                None defers that to the first :meth:`step`.
            mode: mode the controller is in before the first step; a first step in another
                mode switches without blending (there is no previous command to match).
        """
        law.reset_state(self.state, self.config, Mode(mode) is Mode.INTERACTION,
                        None if est is None else float(est.plate_l_m))

    def step_rows(self, est: np.ndarray, ref: np.ndarray, out: np.ndarray) -> None:
        """One control step on packed rows (the allocation-free path of a real-time node).

        Args:
            est: (ESTIMATE.size,) what the vehicle measured.
            ref: (REFERENCE.size,) the set point.
            out: (OUTPUT.size,) written: command and diagnostics.
        """
        if law.ctrl_step(self.config, self.state, est, ref, out):
            self._bounded(out)

    def _bounded(self, out: np.ndarray) -> None:
        """Replace the clipped speeds by the bounded solver's (one step handed to SciPy)."""
        o = law.O
        a = float(out[o.tilt_cmd])
        wrench = out[o.wrench_des_B:o.wrench_des_B + 6]
        assert self._wmap is not None
        lam = bounded_lambda(self._wmap, float(self.config[law.C.lambda_max]), a, wrench)
        out[o.lambda_cmd:o.lambda_cmd + 8] = lam
        out[o.omega:o.omega + 8] = np.sqrt(lam)
        law.allocation_residual(self.config, a, wrench, out[o.lambda_cmd:o.lambda_cmd + 8],
                                out[o.wrench_residual_B:o.wrench_residual_B + 6],
                                self.state[law.S.scratch:])
        out[o.needs_bounded] = 0.0

    def step(self, t: float, est: Estimate, ref: Reference) -> tuple[Command, Diagnostics]:
        """One control step.

        Args:
            t: time [s] (recorded only; the controller advances by ``dt`` per call).
            est: state estimate (arrays as documented in :class:`Estimate`).
            ref: reference; ``ref.mode`` selects the law, a change of it is a mode switch.

        Returns:
            (command, diagnostics); their arrays are new every step. A non-finite estimate
            gives a non-finite command (no exception); call :meth:`reset` before reusing.

        Raises:
            ValueError: ``ref.mode`` is not a :class:`Mode` nor one of its values.
        """
        pack_estimate(est, self._est)
        pack_reference(ref, self._ref)
        out = np.empty(_OUT_SIZE)
        if law.ctrl_step(self.config, self.state, self._est, self._ref, out):
            self._bounded(out)
        mode = Mode.INTERACTION if self._ref[_MODE] else Mode.NAVIGATION
        cmd = Command(out[_OMEGA], out.item(_TILT), out.item(_PLATE))
        return cmd, Diagnostics(t, mode, out)


@runtime_checkable
class ControllerPlugin(Protocol):
    """What a user's controller implements to run in place of the compiled law.

    It is built once per run as ``factory(params, plate_requires_contact=...)`` with the
    controller's parameter copy (the control rate is ``params.control.rate_hz``; one call per
    period of 1 / rate), reset at the scenario's start, then stepped once per control period on
    the packed rows of :mod:`comshift.control.types` (``ESTIMATE.table()``, ``REFERENCE.table()``
    and ``OUTPUT.table()`` list every field with its unit and frame). :class:`Controller` itself
    implements it (``--controller comshift.control.controller:Controller`` runs the paper's law
    through this Python path and gives the default log exactly).

    The loop hands every control step to Python (the same hand-off as the bounded allocator,
    :mod:`comshift.sim.loop`), so a plug-in runs at Python speed.
    """

    def reset(self, est: Estimate | None = None, mode: Mode = Mode.NAVIGATION) -> None:
        """Start over in ``mode``; ``est`` is the first estimate (its plate position)."""

    def step_rows(self, est: np.ndarray, ref: np.ndarray, out: np.ndarray) -> None:
        """One control step.

        Args:
            est: (ESTIMATE.size,) what the vehicle measured (read only).
            ref: (REFERENCE.size,) the set point of the scenario's phase (read only).
            out: (OUTPUT.size,) zeroed before the call; write at least ``omega`` (8,) rotor
                speed commands [rad/s], ``tilt_cmd`` [rad] and ``plate_cmd`` [m]; the
                diagnostics (``rotor_saturated``, ``wrench_des_B``, ``e_p_W`` ...) are logged
                and ``rotor_saturated`` feeds the ``saturated`` outcome.
        """


def load_plugin(spec: Any, option: str) -> tuple[Callable[..., Any] | None, str]:
    """(factory, name) of a plug-in given as an object or as ``module:Class`` text.

    Args:
        spec: None; a class or factory (returned as is); or text ``package.module:Name`` or
            ``path/to/file.py:Name`` (the file is imported as a module).
        option: the option's name for messages (``--controller``).

    Returns:
        (None, "") for None; else the factory and its ``module:Name``.

    Raises:
        ComshiftInputError: text not of that form, a module that cannot be imported or a name
            it lacks, or an object that is not callable.
    """
    if spec is None:
        return None, ""
    if not isinstance(spec, str):
        if isinstance(spec, GuardedFactory):
            return spec, spec.name
        if not callable(spec):
            raise ComshiftInputError(f"{option}: {printable(repr(spec))} is not a class or "
                                     "factory")
        name = f"{getattr(spec, '__module__', '?')}:{getattr(spec, '__qualname__', spec)}"
        return GuardedFactory(spec, name, option), name
    mod_name, sep, attr = spec.rpartition(":")
    if not sep or not mod_name or not attr:
        raise ComshiftInputError(f"{option} {spec}: expected module:Class or file.py:Class")
    try:
        if mod_name.endswith(".py"):
            path = Path(mod_name)
            if not path.is_file():
                raise ComshiftInputError(f"{option} {spec}: no such file {path}")
            name = f"comshift_plugin_{path.stem}"
            mspec = importlib.util.spec_from_file_location(name, path)
            assert mspec is not None and mspec.loader is not None
            module = importlib.util.module_from_spec(mspec)
            sys.modules[name] = module
            mspec.loader.exec_module(module)
        else:
            module = importlib.import_module(mod_name)
    except ComshiftInputError:
        raise
    except Exception as exc:  # an import error of the user's module: one line
        raise ComshiftInputError(
            f"{option} {spec}: cannot import {mod_name} ({type(exc).__name__}: {exc})") from None
    obj = getattr(module, attr, None)
    if obj is None or not callable(obj):
        raise ComshiftInputError(f"{option} {spec}: {mod_name} has no class or factory {attr}")
    return GuardedFactory(obj, spec, option), spec


#: Methods of each kind of plug-in (:class:`ControllerPlugin`, ``AllocatorPlugin``).
_PLUGIN_METHODS = {"controller": ("reset", "step_rows"), "allocator": ("allocate",)}


def _kind(option: str) -> str:
    return "allocator" if "allocator" in option else "controller"


def _failed(name: str, what: str, exc: BaseException) -> PluginError:
    return PluginError(f"plug-in {printable(name)}: {what} raised {type(exc).__name__}: "
                       f"{printable(exc, 300)}")


class GuardedFactory:
    """A plug-in's factory whose products fail only with :class:`~comshift.errors.PluginError`.

    Building checks that the object has its protocol's methods; every call of one is guarded:
    an exception becomes a one-line :class:`~comshift.errors.PluginError` naming the plug-in
    and the method, and a controller's output row is checked for finite rotor speeds, tilt
    and plate commands after each step (an allocator's lambda is checked by
    :func:`comshift.control.allocation.plugin_lambda`). :func:`load_plugin` returns one.

    Args:
        factory: the user's class or factory.
        name: its ``module:Name`` (for messages).
        option: ``--controller`` or ``--allocator`` (which protocol).
    """

    def __init__(self, factory: Callable[..., Any], name: str, option: str) -> None:
        self.factory = factory
        self.name = name
        self.kind = _kind(option)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """Build the plug-in (``factory(*args, **kwargs)``), checked and guarded."""
        try:
            obj = self.factory(*args, **kwargs)
        except ComshiftInputError:
            raise
        except Exception as exc:
            raise _failed(self.name, "construction", exc) from None
        missing = [m for m in _PLUGIN_METHODS[self.kind] if not callable(getattr(obj, m, None))]
        if missing:
            proto = ("allocation.AllocatorPlugin" if self.kind == "allocator"
                     else "controller.ControllerPlugin")
            raise PluginError(f"plug-in {printable(self.name)}: the {self.kind} it built (a "
                              f"{printable(type(obj).__name__)}) has no method "
                              f"{', '.join(missing)} (see comshift.control.{proto})")
        return (_GuardedAllocator if self.kind == "allocator" else _GuardedController)(
            obj, self.name)

    def __repr__(self) -> str:
        return f"GuardedFactory({self.name})"


class _Guarded:
    def __init__(self, inner: Any, name: str) -> None:
        self.inner = inner
        self.name = name

    def __getattr__(self, attr: str) -> Any:  # other attributes of the user's object
        if attr in ("inner", "name"):
            raise AttributeError(attr)
        return getattr(self.inner, attr)


class _GuardedController(_Guarded):
    """A user's controller whose failures are :class:`~comshift.errors.PluginError`."""

    def reset(self, est: Estimate | None = None, mode: Mode = Mode.NAVIGATION) -> None:
        try:
            self.inner.reset(est, mode)
        except ComshiftInputError:
            raise
        except Exception as exc:
            raise _failed(self.name, "reset", exc) from None

    def step_rows(self, est: np.ndarray, ref: np.ndarray, out: np.ndarray) -> None:
        try:
            self.inner.step_rows(est, ref, out)
        except ComshiftInputError:
            raise
        except Exception as exc:
            raise _failed(self.name, "step_rows", exc) from None
        o = law.O
        for field, lo, n in (("omega", o.omega, 8), ("tilt_cmd", o.tilt_cmd, 1),
                             ("plate_cmd", o.plate_cmd, 1)):
            part = out[lo:lo + n]
            if not np.isfinite(part).all():
                raise PluginError(f"plug-in {printable(self.name)}: step_rows wrote {field} = "
                                  f"{printable(np.array2string(part, precision=4), 200)}: "
                                  "must be finite")


class _GuardedAllocator(_Guarded):
    """A user's allocator whose exceptions are :class:`~comshift.errors.PluginError`."""

    def allocate(self, a: float, wrench: np.ndarray) -> Any:
        try:
            return self.inner.allocate(a, wrench)
        except ComshiftInputError:
            raise
        except Exception as exc:
            raise _failed(self.name, "allocate", exc) from None
