"""The true state of a plant (the ``TRUTH`` row, :class:`TrueState`) and the initial state of a run.

Both plants (the reference plant, :mod:`comshift.sim.reference`, and MuJoCo,
:mod:`comshift.sim.mujoco_plant`) publish their state after every physics step as one packed
``TRUTH`` row (:mod:`comshift.rows`): the sensors (:mod:`comshift.sim.sensors`), the log and the
outcome monitor read it. :class:`TrueState` is the Python view of such a row: its attributes read
and write the row in place, so a plant, a kernel and the run driver share one copy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.rows import Field, row

F64 = NDArray[np.float64]

#: The true state of the vehicle after a physics step, as the plants publish it.
TRUTH = row(
    "true state",
    Field("t", 1, "s", "", "simulation time"),
    Field("p_WB", 3, "m", "W", "position of O_B"),
    Field("R_WB", 9, "-", "W<-B", "attitude, (3, 3) row-major"),
    Field("v_WB_W", 3, "m/s", "W", "velocity of O_B"),
    Field("w_WB_B", 3, "rad/s", "B", "angular velocity of B relative to W"),
    Field("omega", 8, "rad/s", "", "rotor speeds Omega_1..Omega_8"),
    Field("tilt", 1, "rad", "B", "back-rotor tilt a about y_B"),
    Field("plate_l", 1, "m", "B", "plate position l along +x_B"),
    Field("f_C_W", 3, "N", "W", "contact force of the wall on the vehicle, at the tip T"),
    Field("f_n", 1, "N", "", "normal contact force (the push force), >= 0"),
    Field("in_contact", 1, "0/1", "", "the tip touches the wall (f_n > 0)"),
    Field("thrust_ceiling", 1, "-", "", "battery sag: thrust ceiling / the fresh one"),
)

_T = TRUTH.ix


def _vec(name: str, shape: tuple[int, ...] | None = None, doc: str = "") -> property:
    s = TRUTH.slice(name)

    def get(self: TrueState) -> F64:
        v = self.row[s]
        return v if shape is None else v.reshape(shape)

    def put(self: TrueState, value: ArrayLike) -> None:
        self.row[s] = np.asarray(value, dtype=float).ravel()

    return property(get, put, doc=doc)


def _scalar(name: str, kind: type = float, doc: str = "") -> property:
    k = TRUTH.offset(name)

    def get(self: TrueState) -> Any:
        return kind(self.row[k])

    def put(self: TrueState, value: float) -> None:
        self.row[k] = float(value)

    return property(get, put, doc=doc)


class TrueState:
    """The plant's true state: a view of one ``TRUTH`` row (:data:`TRUTH`), updated in place.

    Array attributes are views of the row (writing into them writes the row); assigning any
    attribute writes the row too.

    Args:
        data: a ``(TRUTH.size,)`` float64 row to view (not copied); None = a new row at rest
            (R_WB = I).
        values: initial field values by attribute name (``p_WB=...``, ``in_contact=True``).

    Attributes:
        row: the viewed ``(TRUTH.size,)`` float64 row.
    """

    __slots__ = ("row",)

    t = _scalar("t", doc="time [s]")
    p_WB = _vec("p_WB", doc="(3,) position of O_B in W [m]")
    R_WB = _vec("R_WB", (3, 3), doc="(3, 3) attitude, maps B vectors to W")
    v_WB_W = _vec("v_WB_W", doc="(3,) velocity of O_B in W [m/s]")
    w_WB_B = _vec("w_WB_B", doc="(3,) angular velocity of B relative to W, in B [rad/s]")
    omega = _vec("omega", doc="(8,) rotor speeds [rad/s]")
    tilt_rad = _scalar("tilt", doc="back-rotor tilt [rad]")
    plate_l_m = _scalar("plate_l", doc="plate position along +x_B [m]")
    f_C_W = _vec("f_C_W", doc="(3,) contact force on the vehicle in W [N]")
    f_n_N = _scalar("f_n", doc="normal contact force (push force) [N]")
    in_contact = _scalar("in_contact", bool, doc="the tip touches the wall")
    thrust_ceiling = _scalar("thrust_ceiling", doc="thrust ceiling / the fresh one (battery sag)")

    def __init__(self, data: F64 | None = None, **values: Any) -> None:
        if data is None:
            data = TRUTH.zeros()
            data[_T.R_WB:_T.R_WB + 9] = np.eye(3).ravel()
            data[_T.thrust_ceiling] = 1.0
        elif data.shape != (TRUTH.size,) or data.dtype != np.float64:
            raise ValueError(f"a true-state row is ({TRUTH.size},) float64, got "
                             f"{data.shape} {data.dtype}")
        self.row = data
        for name, v in values.items():
            if not isinstance(getattr(type(self), name, None), property):
                raise TypeError(f"TrueState has no field '{name}'")
            setattr(self, name, v)

    def copy(self) -> TrueState:
        """An independent copy (its own row)."""
        return TrueState(self.row.copy())

    def __repr__(self) -> str:
        return (f"TrueState(t={self.t}, p_WB={self.p_WB.tolist()}, tilt_rad={self.tilt_rad}, "
                f"plate_l_m={self.plate_l_m}, f_n_N={self.f_n_N}, "
                f"in_contact={self.in_contact})")


@dataclass(frozen=True, slots=True)
class InitialState:
    """Initial pose, velocity, actuator positions and rotor speeds of a run.

    Attributes:
        p_WB: (3,) position of O_B in W [m].
        q_WB: (4,) attitude quaternion (w, x, y, z), scalar first; normalised by the plants.
        v_WB_W: (3,) velocity of O_B in W [m/s].
        w_WB_B: (3,) angular velocity of B relative to W, in B [rad/s].
        tilt_rad: back-rotor tilt [rad] (clamped to the servo range).
        plate_l_m: plate position along +x_B [m] (clamped to the plate travel).
        omega: (8,) rotor speeds [rad/s]; None = zero.
    """

    p_WB: tuple[float, float, float] = (0.0, 0.0, 1.0)
    q_WB: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    v_WB_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    w_WB_B: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tilt_rad: float = 0.0
    plate_l_m: float = 0.0
    omega: tuple[float, ...] | None = None
