"""The summary of a run (``summary.json``): outcome and per-phase statistics; writing results.

Phase statistics are taken over the settled part of each phase: from ``t_start + settle_s``
(default: half its duration) to its end. While pushing, the position error counts only its
tangential part (the normal offset dp is intended); ``f_contact_peak_N`` is the largest force
over the whole phase (an impact included), ``f_contact_max_N`` over the settled window only.
The creep metrics (tip slip along the wall, yaw and pitch drift, :func:`creep_stats`) are taken
from the end of the phase's ramp to its end.

Every summary records, under ``provenance`` (:func:`provenance`), what made the run: the comshift
version, the command line, the engine and seed, the resolved scenario, both resolved parameter
copies in full with their hashes, the parameter file (and its hash) and the overrides as given,
and the controller and allocator; :func:`comshift.sim.setup.setup_from_provenance` rebuilds the
setup from it. ``contacts`` lists every contact episode with its impact metrics
(:func:`contact_events`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shlex
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from comshift import __version__
from comshift.control.types import Mode
from comshift.errors import ComshiftInputError
from comshift.sim.outcomes import Outcome, advice
from comshift.sim.phases import PhasePlan, wall_of
from comshift.sim.setup import RunSetup

if TYPE_CHECKING:
    import pandas as pd

F64 = NDArray[np.float64]


def _window(df: pd.DataFrame, t: F64, t0: float, t1: float) -> pd.DataFrame:
    """The rows of ``df`` with t0 <= t < t1 (1 ns early at both ends), in their order.

    A log's times increase, so the rows are one block: a slice of ``df`` (no copy of its
    columns; the very rows a boolean mask would select). Other tables are masked.
    """
    if len(t) < 2 or bool(np.all(t[1:] >= t[:-1])):
        i0, i1 = np.searchsorted(t, (t0 - 1e-9, t1 - 1e-9), side="left")
        return df.iloc[int(i0):max(int(i0), int(i1))]
    return df[(t >= t0 - 1e-9) & (t < t1 - 1e-9)]


def _columns(df: pd.DataFrame, names: Sequence[str]) -> F64:
    """``df[list(names)].to_numpy()`` without building the selection's column index.

    (n, k), laid out as pandas gives it (each column contiguous), so products with it round
    as before.
    """
    return np.stack([df[c].to_numpy() for c in names]).T


def creep_stats(df: pd.DataFrame, plan: PhasePlan, n_W: F64 | None,
                p_BT: F64 | None) -> dict[str, Any]:
    """Creep of one phase: tip slip and attitude drift from the end of its ramp to its end.

    Over [t_start + ramp_s, t_end) (the set point is constant there), each the largest excursion
    from the window's first sample:

    - ``tip_slip_m``: the tangential displacement of the alignment-frame tip along the wall,
      |P (p_WT(t) - p_WT(t0))| with p_WT = p_WB + R_WB p_BT and P the projection on the wall
      plane [m] (None without a wall, or when the tip never touched in the window);
    - ``yaw_drift_rad``, ``pitch_drift_rad``: |psi(t) - psi(t0)| (wrapped), |theta(t) -
      theta(t0)| [rad].

    Args:
        df: the run's log.
        plan: the phase.
        n_W: (3,) the wall's outward normal, or None without a wall.
        p_BT: (3,) the tip in B [m] (the plant's), or None.
    """
    from comshift.model.rotations import rotate_rpy_rows_into

    t = df.t_s.to_numpy()
    t0 = plan.t_start + plan.spec.ramp_s
    win = _window(df, t, t0, plan.t_end)
    out: dict[str, Any] = {"drift_from_s": t0, "tip_slip_m": None, "yaw_drift_rad": None,
                           "pitch_drift_rad": None}
    if win.empty:
        return out
    rpy = _columns(win, ("rpy_WB_roll_rad", "rpy_WB_pitch_rad", "rpy_WB_yaw_rad"))
    dyaw = np.angle(np.exp(1j * (rpy[:, 2] - rpy[0, 2])))
    out.update(yaw_drift_rad=float(np.abs(dyaw).max()),
               pitch_drift_rad=float(np.abs(rpy[:, 1] - rpy[0, 1]).max()))
    if n_W is not None and p_BT is not None and win.in_contact.to_numpy().any():
        p = _columns(win, ("p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m"))
        tip = np.empty_like(p)
        rotate_rpy_rows_into(np.ascontiguousarray(rpy), np.asarray(p_BT, dtype=float), tip)
        tip += p
        d = tip - tip[0]
        d = d - np.outer(d @ n_W, n_W)
        out["tip_slip_m"] = float(np.sqrt(np.sum(d * d, axis=1)).max())
    return out


def phase_stats(df: pd.DataFrame, plan: PhasePlan, n_W: F64 | None,
                p_BT: F64 | None = None, omega_max_rad_s: float | None = None) -> dict[str, Any]:
    """Statistics of one phase over its settled window [t_start + settle, t_end), and its creep.

    The creep metrics come from :func:`creep_stats`. ``thrust_margin`` [-] is the smallest share
    of one rotor's thrust limit left over the window: min over steps of 1 - max_i
    (Omega_i / Omega_max)^2, the true rotor speeds against the plant's ``rotor.omega_max_rad_s``
    (0: a rotor at its limit; None without ``omega_max_rad_s``).

    Args:
        df: the run's log (:data:`comshift.sim.log.COLUMNS`).
        plan: the phase.
        n_W: (3,) the wall's outward normal, or None without a wall.
        p_BT: (3,) the tip in B [m] (the plant's), or None: no tip slip.
        omega_max_rad_s: the plant's rotor speed limit [rad/s], or None.
    """
    t0 = plan.t_start + plan.spec.stats_start_s
    t = df.t_s.to_numpy()
    win = _window(df, t, t0, plan.t_end)
    whole = (t >= plan.t_start - 1e-9) & (t < plan.t_end - 1e-9)
    out: dict[str, Any] = {
        "name": plan.spec.name,
        "t_start_s": plan.t_start,
        "t_end_s": plan.t_end,
        "stats_from_s": t0,
        "mode": plan.mode.value,
        "dp_m": plan.dp,
        "plate_l_m": None,
        "f_contact_mean_N": None,
        "f_contact_std_N": None,
        "f_contact_max_N": None,
        "f_contact_peak_N": float(df.f_n_N.to_numpy()[whole].max()) if whole.any() else None,
        "contact_fraction": None,
        "pos_rmse_m": None,
        "att_rmse_rad": None,
        "saturated_fraction": None,
        "thrust_margin": None,
        "samples": len(win),
        **creep_stats(df, plan, n_W, p_BT),
    }
    if win.empty:
        return out
    f = win.f_n_N.to_numpy()
    e = _columns(win, ("p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m")) - _columns(
        win, ("p_WD_W_x_m", "p_WD_W_y_m", "p_WD_W_z_m"))
    if n_W is not None and plan.mode is Mode.INTERACTION and plan.dp is not None and plan.dp > 0:
        e = e - np.outer(e @ n_W, n_W)  # pushing: the normal offset is intended; tangential only
    out.update(
        plate_l_m=float(win.plate_l_m.mean()),
        f_contact_mean_N=float(f.mean()),
        f_contact_std_N=float(f.std()),
        f_contact_max_N=float(f.max()),
        contact_fraction=float(win.in_contact.to_numpy().mean()),
        pos_rmse_m=float(np.sqrt(np.mean(np.sum(e * e, axis=1)))),
        att_rmse_rad=float(np.sqrt(np.mean(win.att_err_rad.to_numpy() ** 2))),
        saturated_fraction=float(win.rotor_saturated.to_numpy().mean()),
    )
    if omega_max_rad_s:
        om = _columns(win, [f"omega_{i}_rad_s" for i in range(1, 9)])
        out["thrust_margin"] = float(1.0 - (om.max(axis=1) / omega_max_rad_s).max() ** 2)
    return out


#: A contact episode ends after this long out of contact [s] (shorter gaps are bounces).
CONTACT_GAP_S = 0.5
#: The force has settled once it stays in contact and within its band for this long [s].
SETTLE_WINDOW_S = 1.0
#: The settling band: the force's range over the window at most max(REL x mean, ABS) [-, N].
SETTLE_BAND_REL, SETTLE_BAND_ABS_N = 0.2, 1.0


def contact_events(df: pd.DataFrame, plans: Sequence[PhasePlan]) -> list[dict[str, Any]]:
    """Impact metrics of every contact episode of a run (the tip against the wall).

    An episode starts when the tip touches the wall and ends at its last contact before
    :data:`CONTACT_GAP_S` out of contact (or at the end of the log). Per episode: the time and
    phase of the first touch, the peak normal force and its time, the bounces (contact lost and
    regained within the episode: on/off toggles), and the time to settle: from the first touch
    to the first time from which the tip stays in contact for :data:`SETTLE_WINDOW_S` with the
    force's range within max(:data:`SETTLE_BAND_REL` x its mean, :data:`SETTLE_BAND_ABS_N`)
    (None if it never does).

    Args:
        df: the run's log (``t_s``, ``in_contact``, ``f_n_N``).
        plans: the scenario's phases.

    Returns:
        One dict per episode, in time order.
    """
    t = df.t_s.to_numpy()
    c = df.in_contact.to_numpy() > 0.5
    f = df.f_n_N.to_numpy()
    on = np.flatnonzero(c)
    if on.size == 0:
        return []
    split = np.flatnonzero(np.diff(t[on]) > CONTACT_GAP_S)
    starts, ends = np.r_[on[0], on[split + 1]], np.r_[on[split], on[-1]]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n_w = max(1, round(SETTLE_WINDOW_S / dt))
    out = []
    for i0, i1 in zip(starts, ends, strict=True):
        cs, fs, ts = c[i0:i1 + 1], f[i0:i1 + 1], t[i0:i1 + 1]
        k = int(np.argmax(fs))
        settle = None
        if cs.size >= n_w:
            from numpy.lib.stride_tricks import sliding_window_view

            fw, cw = sliding_window_view(fs, n_w), sliding_window_view(cs, n_w)
            band = np.maximum(SETTLE_BAND_REL * fw.mean(axis=1), SETTLE_BAND_ABS_N)
            ok = np.flatnonzero(cw.all(axis=1) & (fw.max(axis=1) - fw.min(axis=1) <= band))
            if ok.size:
                settle = float(ts[ok[0]] - ts[0])
        phase = next((p.spec.name for p in plans if p.t_start - 1e-9 <= ts[0] < p.t_end - 1e-9),
                     plans[-1].spec.name)
        out.append({
            "t_touch_s": float(ts[0]), "phase": phase, "t_end_s": float(ts[-1]),
            "peak_force_N": float(fs[k]), "t_peak_s": float(ts[k]),
            "bounces": int(np.count_nonzero(cs[:-1] & ~cs[1:])),
            "settle_time_s": settle,
        })
    return out


def _sha1(data: bytes) -> str:
    return hashlib.sha1(data).hexdigest()[:16]


def params_hash(params: Any) -> str:
    """A short hash of a resolved parameter set (its JSON dump, keys sorted)."""
    return _sha1(json.dumps(params.model_dump(mode="json"), sort_keys=True).encode())


def command_line() -> str:
    """The command line of this process (``comshift ...`` when run through the CLI)."""
    argv = list(sys.argv)
    if argv and (argv[0].endswith(("comshift", "__main__.py"))):
        argv[0] = "comshift"
    return shlex.join(argv) if argv else ""


def jsonable(x: Any, *, nonfinite_as_text: bool = False) -> Any:
    """``x`` as JSON values, recursively (summary.json's provenance, the report's results).

    NumPy scalars become Python numbers, dict keys text, other objects their repr; non-finite
    floats become None, or their text ('nan', 'inf') with ``nonfinite_as_text``.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v, nonfinite_as_text=nonfinite_as_text) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v, nonfinite_as_text=nonfinite_as_text) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return str(x) if nonfinite_as_text else None
    return x if isinstance(x, str | int | float | bool | type(None)) else repr(x)


def provenance(setup: RunSetup) -> dict[str, Any]:
    """What made a run, enough to tell it apart and to run it again.

    Returns:
        ``comshift_version``, ``python``, ``command``, ``engine``, ``seed``, ``scenario`` (the
        resolved scenario), ``scenario_hash``, ``params_file`` (absolute) and
        ``params_file_sha1``, ``overrides`` (the keys as given), ``plant_params`` and
        ``controller_params`` (every resolved value) with their ``*_hash``, ``controller``,
        ``allocator``, ``warnings`` (the parameter warnings of the setup) and
        ``derived_sets`` (scenario keys an alias computed: ``target_force``'s dp).
    """
    scn = setup.scenario.model_dump(mode="json")
    pfile = setup.params_file
    file_hash = None
    if pfile is not None and Path(pfile).is_file():
        file_hash = _sha1(Path(pfile).read_bytes())
    return {
        "comshift_version": __version__,
        "python": platform.python_version(),
        "command": command_line(),
        "engine": setup.engine,
        "seed": setup.seed,
        "scenario": scn,
        "scenario_hash": _sha1(json.dumps(scn, sort_keys=True).encode()),
        "params_file": pfile,
        "params_file_sha1": file_hash,
        "overrides": jsonable(dict(setup.sets), nonfinite_as_text=True),
        "plant_params": setup.plant_params.model_dump(mode="json"),
        "plant_params_hash": params_hash(setup.plant_params),
        "controller_params": setup.controller_params.model_dump(mode="json"),
        "controller_params_hash": params_hash(setup.controller_params),
        "controller": setup.controller_name or "comshift.control.law (compiled, the paper's)",
        "allocator": setup.allocator_name or setup.scenario.allocator,
        "warnings": list(getattr(setup, "warnings", ())),
        "derived_sets": jsonable(dict(getattr(setup, "derived", {}) or {})),
    }


def summarize(
    df: pd.DataFrame,
    plans: Sequence[PhasePlan],
    setup: RunSetup,
    *,
    outcome: Outcome,
    detail: str,
    t_event: float | None,
    wall_time_s: float,
    sim_time_s: float,
) -> dict[str, Any]:
    """The run summary (the ``summary.json`` schema).

    Args:
        df: the run's log.
        plans: the scenario's phases.
        setup: the run's setup.
        outcome: how the run ended.
        detail: the outcome's message ("" for the default one).
        t_event: time of the outcome event [s], None when complete.
        wall_time_s: wall-clock time of the loop [s].
        sim_time_s: simulated time [s].
    """
    scn = setup.scenario
    n_W = wall_of(scn).n_W if scn.wall.enabled else None
    pp = setup.plant_params
    tip = np.array([pp.tip_x_m, 0.0, pp.vertical.tip_z_m])
    return {
        "scenario": scn.name,
        "fast": scn.fast,
        "engine": setup.engine,
        "seed": setup.seed,
        "outcome": outcome.value,
        "outcome_message": detail or advice(outcome),
        "outcome_time_s": t_event,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s,
        "real_time_factor": sim_time_s / wall_time_s if wall_time_s > 0 else None,
        "stats_window": "each phase from t_start_s + settle_s (default: half its duration) to "
        "t_end_s; pos_rmse_m is tangential only while pushing; tip_slip_m, yaw_drift_rad and "
        "pitch_drift_rad: largest excursion from drift_from_s (the end of the ramp) to t_end_s",
        "phases": [phase_stats(df, p, n_W, tip, pp.rotor.omega_max_rad_s) for p in plans],
        "contacts": [{**e, "peak_g": impact_g(e["peak_force_N"], pp.mass.total_kg,
                                              pp.gravity_m_s2)}
                     for e in (contact_events(df, plans) if scn.wall.enabled else [])],
        "provenance": provenance(setup),
    }


def impact_g(peak_force_n: float, mass_kg: float, g_m_s2: float) -> float:
    """An impact peak as the deceleration it gives the whole vehicle [g]: F / (m g)."""
    return float(peak_force_n / (mass_kg * g_m_s2))


def _written_tmp(path: Path, write: Any) -> str:
    """``write(tmp)`` into a new temporary file beside ``path``, flushed to disk; its name.

    The temporary file is removed on any error; an :class:`OSError` (a full disk, a quota, a
    folder removed) is raised again naming ``path``, the file that could not be written.
    """
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                                   dir=path.parent)
    except OSError as exc:
        raise _naming(exc, path) from None
    os.close(fd)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _naming(exc, path) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def _naming(exc: OSError, path: Path) -> OSError:
    """``exc`` as an OSError whose file is ``path`` (pyarrow's errors name no file)."""
    code = exc.errno
    text = exc.strerror or str(exc)
    if code is None and "errno 28" in text.lower():  # pyarrow: "... [errno 28] No space ..."
        code = 28
    if code is not None:
        text = os.strerror(code)
    return OSError(code, f"cannot write it: {text}", str(path))


def atomic_write(path: str | Path, write: Any) -> None:
    """Write ``path`` whole or not at all: a temporary file in the same folder, then a rename.

    ``write(tmp)`` writes the content to the path ``tmp`` (it keeps ``path``'s suffix, so
    writers that infer the format from it still do); the file is flushed to disk and renamed over
    ``path`` (``os.replace``, atomic on one file system). A process killed at any moment leaves
    either the old file or the new one, never a truncated one; the temporary file is removed on
    any error, and an :class:`OSError` (a full disk) names ``path``. The file gets the usual
    mode (0666 less the umask), not the private mode of a temporary file.

    Args:
        path: the file to write.
        write: ``callable(tmp: str)`` that writes the content to ``tmp``.
    """
    atomic_write_all([(path, write)])


def atomic_write_all(files: Sequence[tuple[str | Path, Any]]) -> None:
    """Write several files as one: every one to a temporary file first, then the renames.

    If any of them cannot be written (a full disk), none is replaced: every target keeps what
    it held (or stays absent), the temporary files are removed and the :class:`OSError` names
    the file that failed. The renames come last, in the order given (put the file that marks a
    finished result, ``summary.json``, last).

    Args:
        files: ``(path, write)`` pairs as :func:`atomic_write` takes them.
    """
    done: list[tuple[str, Path]] = []
    try:
        for path, write in files:
            path = Path(path)
            done.append((_written_tmp(path, write), path))
        for i, (tmp, path) in enumerate(done):
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise _naming(exc, path) from None
            done[i] = ("", path)
    finally:
        for tmp, _ in done:
            if tmp:
                Path(tmp).unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """:func:`atomic_write` of UTF-8 ``text``."""
    atomic_write(path, lambda p: Path(p).write_text(text, encoding="utf-8"))


@dataclass
class RunResult:
    """A finished (or stopped) run: its log, summary and the setup that made it."""

    log: pd.DataFrame
    summary: dict[str, Any]
    setup: RunSetup


def write_outputs(result: RunResult, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``log.parquet`` and ``summary.json`` of ``result`` to ``out_dir``, both or neither.

    Both are written to temporary files before either is renamed into place
    (:func:`atomic_write_all`), so a full disk leaves the folder as it was (the previous
    result, or nothing) and the error names the file that did not fit; never a log without its
    summary.

    Returns:
        The two paths.
    """
    log, summary = result.log, result.summary
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_path, sum_path = out / "log.parquet", out / "summary.json"
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    # no dictionary pages: the float columns hardly repeat, and trying them doubles the time
    atomic_write_all([(log_path, lambda p: log.to_parquet(p, index=False, use_dictionary=False)),
                      (sum_path, lambda p: Path(p).write_text(text, encoding="utf-8"))])
    return log_path, sum_path


def attach_observer(result: RunResult, gain: float | None = None) -> RunResult:
    """Run the observer offline on a finished run.

    Adds the estimate columns to the log and, per phase, ``f_est_mean_N``, ``f_est_bias_N``
    (mean of estimate minus truth) and ``f_est_rmse_N`` [N] over the phase's statistics window
    [``stats_from_s``, ``t_end_s``); the summary gains ``observer``.

    Args:
        result: a finished run; its log is not modified.
        gain: K_o [1/s]; None for the observer's default.

    Returns:
        A new result with the extended log and summary, the same setup.
    """
    from comshift.estimation.observer import DEFAULT_GAIN, add_estimates, nan_mean

    gain = DEFAULT_GAIN if gain is None else gain
    scn = result.setup.scenario
    n_W = wall_of(scn).n_W if scn.wall.enabled else None
    log = add_estimates(result.log, result.setup.controller_params, n_W, gain)
    summary = dict(result.summary)
    t = log.t_s.to_numpy()
    f_est = log.f_n_est_N.to_numpy()
    f_true = log.f_n_N.to_numpy() if n_W is not None else f_est
    phases = []
    for ph in summary["phases"]:
        ph = dict(ph)
        win = (t >= ph["stats_from_s"] - 1e-9) & (t < ph["t_end_s"] - 1e-9)
        if n_W is None or not win.any():
            ph.update(f_est_mean_N=None, f_est_bias_N=None, f_est_rmse_N=None)
        else:
            est = f_est[win]
            err = est - f_true[win]
            ph.update(f_est_mean_N=nan_mean(est), f_est_bias_N=float(err.mean()),
                      f_est_rmse_N=float(np.sqrt(np.mean(err**2))))
        phases.append(ph)
    summary["phases"] = phases
    summary["observer"] = {
        "method": "momentum-based external wrench observer (Tomic et al. 2017), offline on the "
        "measured log with the controller's parameter copy",
        "gain_1_s": gain,
    }
    return RunResult(log, summary, result.setup)


# --------------------------------------------------------------------------- reading a record
#: Largest ``summary.json`` read back [bytes] (a real one is some 50 kB).
MAX_SUMMARY_BYTES = 64 << 20
#: Provenance fields a rerun or a plot needs, and their JSON types (None: null).
_PROV_REQUIRED: dict[str, tuple[Any, ...]] = {
    "engine": (str,), "seed": (int,), "scenario": (dict,), "plant_params": (dict,),
    "controller_params": (dict,)}
_PROV_OPTIONAL: dict[str, tuple[Any, ...]] = {
    "controller": (str, None), "allocator": (str, None), "overrides": (dict, None),
    "params_file": (str, None)}
#: Largest seed read back from a record (numpy's seeds are whole numbers >= 0).
MAX_SEED = 2**64 - 1
#: Most phases a summary may list (a plot draws one boundary per phase).
MAX_PHASES = 10_000


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"number {text[:40]} is out of range")
    return v


def read_summary(path: str | Path) -> Any:
    """The JSON document of a ``summary.json`` (any JSON value: :func:`check_summary` next).

    NaN, Infinity and numbers beyond the float range are refused (comshift never writes them).

    Raises:
        ComshiftInputError: a missing, unreadable or too large file, not UTF-8, not JSON.
    """
    p = Path(path)
    try:
        if p.stat().st_size > MAX_SUMMARY_BYTES:
            raise ComshiftInputError(f"{p}: larger than the limit of {MAX_SUMMARY_BYTES} bytes")
        raw = p.read_bytes()
    except OSError as exc:
        raise ComshiftInputError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(raw.decode("utf-8"), parse_constant=_reject_constant,
                          parse_float=_finite_float)
    except UnicodeDecodeError as exc:
        raise ComshiftInputError(f"{p}: not a UTF-8 text file ({exc.reason} at byte "
                                 f"{exc.start})") from None
    except json.JSONDecodeError as exc:
        raise ComshiftInputError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno})"
                                 ) from None
    except RecursionError:
        raise ComshiftInputError(f"{p}: not valid JSON (nested too deep)") from None
    except ValueError as exc:  # NaN, 1e999, an integer of more than 4300 digits
        text = " ".join(str(exc).split())[:120]
        raise ComshiftInputError(f"{p}: not a comshift summary ({text})") from None


def _type_rule(source: str, name: str, value: Any, types: tuple[Any, ...]) -> None:
    """One line naming ``name`` unless ``value`` has one of the JSON ``types``."""
    from comshift.params.load import short_repr

    ok = any(value is None if t is None else
             (isinstance(value, t) and not isinstance(value, bool)) for t in types)
    if ok:
        return
    want = " or ".join("null" if t is None else {dict: "an object", list: "a list", str: "text",
                                                   int: "a whole number", float: "a number"
                                                   }.get(t, t.__name__) for t in types)
    raise ComshiftInputError(f"{source}: {name} = {short_repr(value)} must be {want}")


def check_summary(summary: Any, source: str) -> dict[str, Any]:
    """Check the fields of a ``summary.json`` that ``comshift plot`` and ``rerun`` read.

    Returns:
        ``summary`` (a dict).

    Raises:
        ComshiftInputError: one line naming the file, the field and the rule.
    """
    if not isinstance(summary, dict):
        raise ComshiftInputError(f"{source}: must hold a JSON object (a run summary), got "
                                 f"{type(summary).__name__}")
    for name, types in (("scenario", (str, None)), ("engine", (str, None)),
                        ("outcome", (str, None)), ("outcome_time_s", (int, float, None)),
                        ("phases", (list, None)), ("provenance", (dict, None))):
        _type_rule(source, name, summary.get(name), types)
    phases = summary.get("phases") or []
    if len(phases) > MAX_PHASES:
        raise ComshiftInputError(f"{source}: phases: {len(phases)} phases, more than the limit "
                                 f"of {MAX_PHASES}")
    for i, ph in enumerate(phases):
        _type_rule(source, f"phases.{i}", ph, (dict,))
        _type_rule(source, f"phases.{i}.name", ph.get("name"), (str,))
        for k in ("t_start_s", "t_end_s"):
            _type_rule(source, f"phases.{i}.{k}", ph.get(k), (int, float))
        if not ph["t_start_s"] <= ph["t_end_s"]:
            raise ComshiftInputError(f"{source}: phases.{i}: t_start_s = {ph['t_start_s']} must "
                                     f"not be after t_end_s = {ph['t_end_s']}")
    return summary


def check_provenance(prov: Any, source: str) -> dict[str, Any]:
    """Check the types of a summary's ``provenance`` before a setup is built from it.

    Raises:
        ComshiftInputError: one line naming ``provenance.<field>`` and the rule.
    """
    from comshift.sim.engines import ENGINES

    if not isinstance(prov, dict):
        raise ComshiftInputError(f"{source}: no provenance (written by comshift before 0.2?)")
    for name, types in _PROV_REQUIRED.items():
        if name not in prov:
            raise ComshiftInputError(f"{source}: provenance.{name} is missing (not a complete "
                                     "record)")
        _type_rule(source, f"provenance.{name}", prov[name], types)
    for name, types in _PROV_OPTIONAL.items():
        _type_rule(source, f"provenance.{name}", prov.get(name), types)
    if prov["engine"] not in ENGINES:
        raise ComshiftInputError(f"{source}: provenance.engine = {prov['engine'][:40]!r}: "
                                 f"choose one of {', '.join(ENGINES)}")
    if not 0 <= prov["seed"] <= MAX_SEED:
        from comshift.params.load import short_repr

        raise ComshiftInputError(f"{source}: provenance.seed = {short_repr(prov['seed'])} must "
                                 "be in 0..2^64-1")
    return prov


def recorded_plugins(prov: Any) -> dict[str, str]:
    """The plug-ins a provenance record names: ``{"controller": "pkg.mod:Class", ...}``.

    Only ``module:Class`` (or ``file.py:Class``) texts are plug-ins; the compiled law's
    description and ``pinv``/``bounded`` are not.
    """
    if not isinstance(prov, dict):
        return {}
    out = {}
    for kind in ("controller", "allocator"):
        v = prov.get(kind)
        if isinstance(v, str) and ":" in v:
            out[kind] = v
    return out


def setup_of_record(prov: Any, source: str, *, controller: Any = None,
                    allocator: Any = None, runnable: bool = True) -> RunSetup:
    """The setup a summary's provenance records, **without importing the plug-ins it names**.

    A run folder is data: code it names (a controller or allocator ``module:Class``, a file
    path) is never imported from it. The plug-ins of the new setup are ``controller`` and
    ``allocator`` as the caller gives them (from the command line) or none.

    Args:
        prov: ``summary["provenance"]``.
        source: the summary file, for messages.
        controller: a plug-in controller (``module:Class``) given by the user, or None.
        allocator: a plug-in allocator given by the user, or None.
        runnable: also check what a run checks first (plate limits, run size, hover).

    Raises:
        ComshiftInputError: a record of the wrong types or no longer valid (one line).
    """
    import dataclasses

    from comshift.control.controller import load_plugin
    from comshift.sim import setup as st

    prov = check_provenance(prov, source)
    data = {**prov, "controller": "", "allocator": ""}  # never imported from the record
    try:
        setup = st.setup_from_provenance(data)
    except ComshiftInputError as exc:
        raise ComshiftInputError(f"{source}: {exc}") from None
    if runnable:
        try:
            st._check_plate(setup.scenario, setup.controller_params)
            st._check_plate_time(setup.scenario, setup.controller_params)
            st.check_run_size(setup.scenario, setup.plant_params, setup.controller_params)
            st.check_feasible(setup.scenario, setup.plant_params)
        except ComshiftInputError as exc:
            raise ComshiftInputError(f"{source}: provenance: {exc}") from None
    if controller is not None and allocator is not None:
        raise ComshiftInputError("--controller and --allocator: give one (a plug-in controller "
                                 "does its own allocation)")
    c_factory, c_name = load_plugin(controller, "--controller")
    a_factory, a_name = load_plugin(allocator, "--allocator")
    return dataclasses.replace(setup, controller=c_factory, controller_name=c_name,
                               allocator=a_factory, allocator_name=a_name)
