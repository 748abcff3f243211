"""Numbers as table cells: the one formatter of the report's and the fault matrix's tables."""

from __future__ import annotations

import math
from typing import Any


def cell_text(v: Any, digits: int = 2) -> str:
    """``v`` as the text of a Markdown or HTML table cell.

    A float is written with ``digits`` decimals (``f"{v:.{digits}f}"``); None and a non-finite
    float (a value that was not measured) are ``-``; a bool is ``yes`` or ``no``; anything else
    its ``str``.

    Args:
        v: the value (a float's unit is the column's).
        digits: decimals of a float (2 unless told).
    """
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)
