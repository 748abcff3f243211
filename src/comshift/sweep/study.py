"""Study files: a sweep written down as YAML (``comshift sweep --study FILE``).

Keys (all optional but ``scenario`` and ``vary``): ``title``, ``description``, ``scenario``
(bundled name or a path relative to the study file), ``engine``, ``params`` (path relative to the
study file), ``vary``, ``draw`` and ``set`` (lists of the command-line texts), ``seeds``,
``draw_seed``, ``phase``, ``limit`` (``NAME=VALUE`` texts, as ``--limit``), and ``plot``
(``x``, ``y``, ``line``). Options given on the command line
take precedence over the file's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from comshift.params.load import read_yaml, validate
from comshift.scenarios.load import library_names


class PlotSpec(BaseModel):
    """Default plot axes of a study."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    x: str | None = None
    y: str | None = None
    line: str | None = None


class Study(BaseModel):
    """A sweep definition in a file (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    title: str = ""
    description: str = ""
    scenario: str
    engine: str = "mujoco"
    params: str | None = None
    vary: Annotated[list[str], Field(min_length=1)]
    draw: list[str] = []
    set: list[str] = []
    seeds: Annotated[int, Field(ge=1)] = 1
    draw_seed: int = 0
    phase: str | None = None
    limit: list[str] = []
    plot: PlotSpec = PlotSpec()


def load_study(path: str | Path) -> Study:
    """Read a study file; relative scenario and parameter paths are taken from its folder.

    Raises:
        ComshiftInputError: a missing or malformed file, or an unknown key (one line).
    """
    p = Path(path)
    study = validate(Study, read_yaml(p), str(p))
    updates = {}
    if study.scenario not in library_names() and not Path(study.scenario).is_absolute():
        updates["scenario"] = str(p.parent / study.scenario)
    if study.params is not None and not Path(study.params).is_absolute():
        updates["params"] = str(p.parent / study.params)
    return study.model_copy(update=updates) if updates else study
