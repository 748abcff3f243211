"""Helpers shared by the sub-commands: JSON output, tables, parameter loading."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from comshift.errors import ComshiftInputError

if TYPE_CHECKING:
    from comshift.params import PlatformParams


def add_params_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` (partial YAML over the bundled default)."""
    p.add_argument(
        "--params", metavar="FILE", help="platform parameter YAML (partial, over the default)"
    )


def add_plugin_args(p: argparse.ArgumentParser) -> None:
    """Add ``--controller module:Class`` and ``--allocator pinv|bounded|module:Class``."""
    p.add_argument(
        "--controller", metavar="MODULE:CLASS",
        help="a controller of your own instead of the compiled law (module:Class or "
        "file.py:Class; protocol: comshift.control.controller.ControllerPlugin)")
    p.add_argument(
        "--allocator", metavar="NAME|MODULE:CLASS",
        help="pinv (the paper's, clipped), bounded, or an allocator of your own for the steps "
        "whose pseudo-inverse leaves the rotor box (module:Class or file.py:Class; protocol: "
        "comshift.control.allocation.AllocatorPlugin; example: "
        "examples/prioritised_allocator.py:PrioritisedAllocator)")


def plugin_options(args: argparse.Namespace, sets: dict[str, Any]) -> dict[str, Any]:
    """``resolve`` keywords of ``--controller``/``--allocator`` (pinv, bounded: into ``sets``)."""
    alloc = getattr(args, "allocator", None)
    if alloc in ("pinv", "bounded"):
        sets["allocator"] = alloc
        alloc = None
    return {"controller": getattr(args, "controller", None), "allocator": alloc}


def params_from_args(args: argparse.Namespace, overrides: Sequence[str] = ()) -> PlatformParams:
    """Resolve the platform parameters named by ``--params`` plus ``key=value`` overrides."""
    from comshift.params import load_params
    from comshift.params.load import parse_assignment

    over = dict(parse_assignment(s) for s in overrides)
    return load_params(getattr(args, "params", None), over)


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON (NaN and inf rejected: they are not JSON)."""
    print(json.dumps(obj, indent=2, allow_nan=False))


def format_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A plain aligned text table; floats with 4 significant digits."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.4g}"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(cell(x) for x in v) + "]"
        return str(v)

    body = [[cell(v) for v in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h)
              for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in body]
    return "\n".join(out)


def check_png_path(path: str | None) -> Path | None:
    """Validate a ``--plot`` target: it must end in .png and its folder must exist."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise ComshiftInputError(f"--plot {path}: the file name must end in .png")
    if not p.parent.exists():
        raise ComshiftInputError(f"--plot {path}: folder {p.parent} does not exist")
    return p
