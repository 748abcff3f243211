"""Force-exertion factor h_f of the paper's comparison table (`table_comp`).

h_f = f_p / (9.8 m0 n_t): the largest stable push force f_p [N] per unit weight and per tilting axis
used for pushing. The paper uses 9.8 m/s^2 here (not 9.81); so does this module.

The bundled rows are the paper's table. Its printed h_f for s3 (0.76) does not match its own
formula: 30 / (9.8 * 4.0 * 1) = 0.765, which rounds to 0.77. Both values are kept
(``h_f`` computed, ``h_f_paper`` printed); nothing is adjusted.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from comshift.errors import ComshiftInputError
from comshift.params.load import format_validation_error, read_text_file, read_yaml_any
from comshift.params.schema import MASS_KG, check_label

#: Gravity constant the paper uses in h_f [m/s^2].
G_HF = 9.8
#: Columns a user row file must have.
COLUMNS = ("system", "mass_kg", "dof", "n_tilt", "f_p_N")


def force_factor(f_p_n: float, mass_kg: float, n_tilt: int) -> float:
    """h_f = f_p / (9.8 m0 n_t) [-].

    Args:
        f_p_n: largest push force f_p [N].
        mass_kg: total mass m0 [kg].
        n_tilt: number of tilting axes used for pushing n_t [-].
    """
    return f_p_n / (G_HF * mass_kg * n_tilt)


@dataclass(frozen=True)
class HfRow:
    """One platform of the comparison.

    Attributes:
        system: label.
        mass_kg: total mass m0 [kg].
        dof: actuated degrees of freedom [-].
        n_tilt: tilting axes used for pushing n_t [-].
        f_p_n: largest push force f_p [N].
        h_f_paper: the value printed in the paper, None for user rows.
    """

    system: str
    mass_kg: float
    dof: int
    n_tilt: int
    f_p_n: float
    h_f_paper: float | None = None

    @property
    def h_f(self) -> float:
        """h_f computed from the row [-]."""
        return force_factor(self.f_p_n, self.mass_kg, self.n_tilt)

    def as_json(self) -> dict[str, Any]:
        """JSON-ready dict: system, mass_kg, dof, n_tilt, f_p_N, h_f, h_f_paper."""
        return {
            "system": self.system,
            "mass_kg": self.mass_kg,
            "dof": self.dof,
            "n_tilt": self.n_tilt,
            "f_p_N": self.f_p_n,
            "h_f": self.h_f,
            "h_f_paper": self.h_f_paper,
        }


#: The paper's table (s1 = this platform, scenarios 1 and 2; s2 Hwang, s3 Voliro, s4 Bart).
PAPER_ROWS: tuple[HfRow, ...] = (
    HfRow("s1 (scenario 1)", 3.12, 5, 1, 28.0, 0.92),
    HfRow("s1 (scenario 2)", 3.12, 5, 1, 15.0, 0.49),
    HfRow("s2", 3.30, 5, 2, 40.0, 0.62),
    HfRow("s3", 4.00, 6, 1, 30.0, 0.76),
    HfRow("s4", 1.50, 4, 2, 15.0, 0.51),
)


#: Largest push force of a row [N]: ten times a 1000 kg vehicle's weight.
MAX_PUSH_N = 1e5


def _label(v: Any) -> str:
    return check_label("system", str(v).strip()[:200])


_Count = Annotated[int, Field(ge=1, le=1000, description="a count of axes or degrees of freedom")]


class _Row(BaseModel):
    """The columns of a user row and their rules (other columns are ignored)."""

    model_config = ConfigDict(frozen=True, allow_inf_nan=False)

    system: Annotated[str, BeforeValidator(_label)]
    mass_kg: Annotated[float, Field(gt=0.0, le=MASS_KG[1], description="a multirotor's mass")]
    dof: _Count
    n_tilt: _Count
    f_p_N: Annotated[float, Field(gt=0.0, le=MAX_PUSH_N, description="a multirotor's push")]


def row_from_mapping(data: Any, where: str) -> HfRow:
    """Validate one user row (keys of :data:`COLUMNS`; extra keys are ignored).

    Args:
        data: mapping from column name to value.
        where: location for messages, e.g. ``rows.csv: row 3``.

    Raises:
        ComshiftInputError: one line: a missing column, or the column, its value and the rule.
    """
    if not isinstance(data, dict):
        raise ComshiftInputError(f"{where}: must be a mapping of {', '.join(COLUMNS)}")
    for col in COLUMNS:
        if col not in data or data[col] is None or str(data[col]).strip() == "":
            raise ComshiftInputError(f"{where}: missing column '{col}'")
    try:
        r = _Row.model_validate({c: data[c] for c in COLUMNS})
    except ValidationError as exc:
        raise ComshiftInputError(format_validation_error(exc, where, _Row)) from None
    return HfRow(r.system, r.mass_kg, r.dof, r.n_tilt, r.f_p_N)


def _records_csv(path: Path) -> list[Any]:
    """Rows of a CSV file with a header line, as dicts."""
    reader = csv.DictReader(io.StringIO(read_text_file(path), newline=""))
    try:
        header = [h.strip() for h in (reader.fieldnames or [])]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            from comshift.params.load import NAME_LIKE
            from comshift.text import printable

            if header and all(NAME_LIKE.fullmatch(h) for h in header):
                seen = f"header: {printable(', '.join(header))}"
            else:  # not a header of names: the file's text is not echoed
                seen = (f"the first line is not a header of column names ({len(header)} "
                        "fields; the file's content is not shown)" if header else "header: empty")
            raise ComshiftInputError(f"{path}: missing column '{missing[0]}' ({seen})")
        return [{(k or "").strip(): v for k, v in rec.items()} for rec in reader]
    except csv.Error as exc:
        raise ComshiftInputError(f"{path}: not a valid CSV file ({exc})") from None


def _records_yaml(path: Path) -> list[Any]:
    """Rows of a YAML file: a list of mappings, or a mapping with key ``rows``."""
    data = read_yaml_any(path)  # the one safe reader: size, depth and alias limits
    if isinstance(data, dict) and "rows" in data:
        data = data["rows"]
    if not isinstance(data, list):
        raise ComshiftInputError(f"{path}: expected a list of rows (or a mapping with 'rows')")
    return data


def read_rows(path: str | Path) -> list[HfRow]:
    """Read and validate user rows from a CSV (``.csv``) or YAML (``.yaml``, ``.yml``) file.

    Args:
        path: file with columns system, mass_kg, dof, n_tilt, f_p_N.

    Returns:
        The validated rows, in file order.

    Raises:
        ComshiftInputError: one line naming the file, the row and the rule.
    """
    p = Path(path)
    if not p.is_file():
        raise ComshiftInputError(f"{p}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        records = _records_csv(p)
    elif suffix in (".yaml", ".yml"):
        records = _records_yaml(p)
    else:
        raise ComshiftInputError(f"{p}: file name must end in .csv, .yaml or .yml")
    if not records:
        raise ComshiftInputError(f"{p}: no rows")
    return [row_from_mapping(rec, f"{p}: row {i}") for i, rec in enumerate(records, start=1)]


def hf_table(extra_rows: tuple[HfRow, ...] | list[HfRow] = ()) -> list[HfRow]:
    """The paper's rows followed by ``extra_rows``."""
    return [*PAPER_ROWS, *extra_rows]
