"""comshift: aerial manipulators whose centre of mass moves in flight.

Model, control, simulate and analyse the H-shaped coaxial octocopter with tilting back rotors and a
shifting-mass plate of Hui et al., "Dynamic Center-of-Mass Displacement in Aerial Manipulation".

The names a user needs first are here (imported when first used, so ``import comshift`` stays
light)::

    import comshift
    setup = comshift.resolve(comshift.load_scenario("scenario1-fast-v1"), engine="mujoco",
                             sets={"controller.mass.total_kg": 3.3})
    result = comshift.run(setup)          # a RunResult: .log (DataFrame), .summary, .setup

``load_params``, ``Controller``, ``Fleet`` and the types ``RunSetup``, ``RunResult``,
``Outcome``, ``Scenario``, ``PlatformParams`` are here too; everything else lives in the
subpackages (``docs/develop.md`` shows the layout).
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("comshift")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

#: Public name -> module that defines it.
_EXPORTS = {
    "run": "comshift.sim.run",
    "resolve": "comshift.sim.setup",
    "RunSetup": "comshift.sim.setup",
    "RunResult": "comshift.sim.summary",
    "write_outputs": "comshift.sim.summary",
    "Outcome": "comshift.sim.outcomes",
    "Fleet": "comshift.sim.fleet",
    "ENGINES": "comshift.sim.engines",
    "load_scenario": "comshift.scenarios.load",
    "Scenario": "comshift.scenarios.schema",
    "load_params": "comshift.params.load",
    "PlatformParams": "comshift.params.schema",
    "Controller": "comshift.control.controller",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'comshift' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
