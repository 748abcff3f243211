"""comshift: aerial manipulators whose centre of mass moves in flight.

Model, control, simulate and analyse the H-shaped coaxial octocopter with tilting back rotors and a
shifting-mass plate of Hui et al., "Dynamic Center-of-Mass Displacement in Aerial Manipulation".
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("comshift")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
