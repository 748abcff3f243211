r"""Text for people: table cells, and input names and keys made safe to print.

:func:`cell_text` is the one formatter of the report's and the fault matrix's tables;
:func:`printable` is the one helper that every error message uses where it echoes a name or
a key from a file or the command line (a control character, such as ``\x1b[31m`` or a
newline, would otherwise reach the terminal raw).
"""

from __future__ import annotations

import math
import unicodedata
from typing import Any

#: Unicode categories written as escapes: controls, format characters (bidirectional overrides,
#: zero-width characters), line and paragraph separators, surrogates, unassigned code points.
_ESCAPED_CATEGORIES = frozenset({"Cc", "Cf", "Zl", "Zp", "Cs", "Co", "Cn"})
#: Characters of an echoed name or key (longer ones are cut, with "...").
MAX_ECHO = 120


def _escape(ch: str) -> str:
    code = ord(ch)
    if ch in "\n\r\t":
        return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}[ch]
    if code < 0x100:
        return f"\\x{code:02x}"
    if code < 0x10000:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def needs_escape(ch: str) -> bool:
    """Whether ``ch`` is written as an escape by :func:`printable` (a control character)."""
    return unicodedata.category(ch) in _ESCAPED_CATEGORIES


def printable(value: Any, limit: int = MAX_ECHO) -> str:
    r"""``str(value)`` safe to print: control characters as escapes, at most ``limit`` long.

    Control and format characters (``\x1b``, a newline, a bidirectional override ``\u202e``,
    ...) become Python-style escapes (``\x1b``, ``\n``, ``\u202e``); everything else is kept
    as it is, so an ordinary name reads unchanged. The one helper of every message that echoes
    an input name or key.

    Args:
        value: a name or key from a file or the command line (any object: its ``str``).
        limit: the most characters returned (longer text ends in ``...``).
    """
    try:
        text = value if isinstance(value, str) else str(value)
    except Exception:
        text = f"<{type(value).__name__}>"
    if len(text) > 4 * limit:
        text = text[: 4 * limit]
    out = escape_controls(text)
    return out if len(out) <= limit else out[: max(0, limit - 3)] + "..."


def escape_controls(text: str) -> str:
    """``text`` with every character :func:`needs_escape` names written as its escape."""
    return "".join(_escape(c) if needs_escape(c) else c for c in text)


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
