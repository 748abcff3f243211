"""Sweep definitions: ``--vary``, ``--draw`` and ``--set`` texts, aliases, and the runs they make.

A sweep is one scenario over the cartesian product of its axes (``--vary KEY=START:STOP:N`` or
``KEY=V1,V2,...``), each cell repeated ``seeds`` times. ``--draw KEY=uniform:LO:HI`` (or
``normal:MEAN:STD``, ``loguniform:LO:HI``) draws a value per replicate from a generator seeded with
``(draw_seed, replicate)``: replicate r gets the same draws in every cell (common random numbers),
so cells differ by their axis values only and the draws are reproducible. ``--set KEY=VALUE`` fixes
a key for every run.

Keys are scenario keys (``phases.4.dp_m``, ``wall.friction``; a phase may be named instead of
numbered: ``phases.hold.dp_m``), parameter keys (``params.X`` both copies, ``plant.X`` or
``controller.X`` one copy) or the aliases of :data:`ALIASES`. Every run is a
:class:`~comshift.sim.pool.RunSpec` whose overrides are concrete keys, so any row can be rerun
with ``comshift simulate SCENARIO --set KEY=VALUE ...``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from comshift import __version__
from comshift.errors import ComshiftInputError
from comshift.params.load import load_yaml_text, parse_assignment
from comshift.scenarios.keys import (
    DEFERRED,
    apply_transform,
    clean,
    is_param_key,
    target_key,
)
from comshift.scenarios.load import library_names, load_scenario
from comshift.scenarios.schema import Scenario
from comshift.sim.pool import RunSpec

#: Format version of ``sweep.json``.
FORMAT = 1
DISTRIBUTIONS = ("uniform", "normal", "loguniform")
#: Most values of one ``--vary`` axis (checked before any value is made).
MAX_AXIS_VALUES = 10_000
#: Most runs of one sweep (cells times ``--seeds``), checked before any run is listed.
MAX_RUNS = 100_000


# -------------------------------------------------------------------------------------------
# Parsing
# -------------------------------------------------------------------------------------------
def _split_kv(text: str, option: str, form: str) -> tuple[str, str]:
    if "=" not in text:
        raise ComshiftInputError(f"{option} '{text}': expected {form}")
    key, rhs = text.split("=", 1)
    key, rhs = key.strip(), rhs.strip()
    if not key or not rhs:
        raise ComshiftInputError(f"{option} '{text}': expected {form}")
    return key, rhs


def _number(raw: str, text: str, option: str, what: str) -> float:
    try:
        x = float(raw)
    except ValueError:
        raise ComshiftInputError(f"{option} '{text}': {what} '{raw}' is not a number") from None
    if not math.isfinite(x):
        raise ComshiftInputError(f"{option} '{text}': {what} must be finite")
    return x


VARY_FORM = ("KEY=START:STOP:N (N evenly spaced values, ends included), KEY=V1,V2,... or, for "
             "vectors, KEY=[A,B,C];[D,E,F]")


def _split_values(rhs: str) -> list[str]:
    """Split a value list on ``;`` or on commas outside brackets (``[1,2],[3,4]``)."""
    if ";" in rhs:
        return [v.strip() for v in rhs.split(";")]
    out, depth, cur = [], 0, ""
    for ch in rhs:
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return out


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """``'plate=0:0.18:4'`` -> ``('plate', [0.0, 0.06, 0.12, 0.18])``; ``'k=a,b'`` -> a list.

    Vector values: ``'controller.control.K_p=[22,22,80];[40,40,80]'`` (or with commas between
    the brackets) -> two lists; a vector element is a key with an index
    (``controller.control.K_p.0=22:40:5``).

    Raises:
        ComshiftInputError: one line naming the text and the expected form.
    """
    key, rhs = _split_kv(text, "--vary", VARY_FORM)
    if ":" in rhs and "[" not in rhs:
        parts = rhs.split(":")
        if len(parts) != 3:
            raise ComshiftInputError(f"--vary '{text}': expected {VARY_FORM}")
        start = _number(parts[0], text, "--vary", "START")
        stop = _number(parts[1], text, "--vary", "STOP")
        try:
            n = int(parts[2])
        except ValueError:
            raise ComshiftInputError(
                f"--vary '{text}': N '{parts[2]}' must be a whole number of values"
            ) from None
        if n < 1:
            raise ComshiftInputError(f"--vary '{text}': N = {n} must be at least 1")
        if n > MAX_AXIS_VALUES:
            raise ComshiftInputError(
                f"--vary '{text}': N = {n} is more than the limit of {MAX_AXIS_VALUES} values")
        values = [clean(v) for v in np.linspace(start, stop, n)] if n > 1 else [clean(start)]
    else:
        try:
            values = [load_yaml_text(v) for v in _split_values(rhs)]
        except yaml.YAMLError:
            raise ComshiftInputError(f"--vary '{text}': a value is not valid YAML") from None
        if any(v is None or v == "" for v in values):
            raise ComshiftInputError(f"--vary '{text}': empty value in the list")
        values = [[clean(x) for x in v] if isinstance(v, list) else clean(v) for v in values]
    if len(set(map(repr, values))) != len(values):
        raise ComshiftInputError(f"--vary '{text}': repeated values")
    return key, values


DRAW_FORM = "KEY=uniform:LO:HI, KEY=normal:MEAN:STD or KEY=loguniform:LO:HI"


def parse_draw(text: str) -> tuple[str, str, float, float]:
    """``'friction=uniform:0.2:0.8'`` -> ``('friction', 'uniform', 0.2, 0.8)``.

    Raises:
        ComshiftInputError: one line naming the text and the expected form.
    """
    key, rhs = _split_kv(text, "--draw", DRAW_FORM)
    parts = rhs.split(":")
    if len(parts) != 3 or parts[0] not in DISTRIBUTIONS:
        raise ComshiftInputError(f"--draw '{text}': expected {DRAW_FORM}")
    a = _number(parts[1], text, "--draw", "the first number")
    b = _number(parts[2], text, "--draw", "the second number")
    if parts[0] in ("uniform", "loguniform") and not a < b:
        raise ComshiftInputError(f"--draw '{text}': LO must be below HI")
    if parts[0] == "loguniform" and a <= 0:
        raise ComshiftInputError(f"--draw '{text}': loguniform needs LO > 0")
    if parts[0] == "normal" and b <= 0:
        raise ComshiftInputError(f"--draw '{text}': STD must be positive")
    return key, parts[0], a, b


# -------------------------------------------------------------------------------------------
# Definition
# -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One ``--vary``: its values (in the alias's units) and the concrete key they set."""

    text: str
    name: str
    key: str
    transform: str
    values: tuple[Any, ...]

    def concrete(self, value: Any, k_t: float) -> Any:
        """The value written to :attr:`key` for ``value``."""
        return apply_transform(self.transform, value, k_t)


@dataclass(frozen=True)
class Draw:
    """One ``--draw``: a distribution over the values of one key."""

    text: str
    name: str
    key: str
    transform: str
    dist: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator) -> float:
        """One value (6 significant digits) in the alias's units."""
        if self.dist == "uniform":
            x = rng.uniform(self.a, self.b)
        elif self.dist == "loguniform":
            x = math.exp(rng.uniform(math.log(self.a), math.log(self.b)))
        else:
            x = rng.normal(self.a, self.b)
        return float(clean(x, 6))

    def probes(self) -> tuple[float, ...]:
        """Values checked before the sweep starts (the ends, or the mean)."""
        return (self.a,) if self.dist == "normal" else (self.a, self.b)


def drawn_values(draws: Sequence[Draw], seeds: int, draw_seed: int) -> list[list[float]]:
    """The values of ``draws`` for replicates 0 .. ``seeds`` - 1: ``[replicate][draw]``.

    Replicate r draws from a generator seeded with ``(draw_seed, r)``, in the order of
    ``draws`` (the values of every cell of that replicate).
    """
    out = []
    for r in range(seeds):
        rng = np.random.default_rng([draw_seed, r])
        out.append([d.sample(rng) for d in draws])
    return out


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its spec, its place in the grid, its alias values and identity."""

    spec: RunSpec
    cell: int
    replicate: int
    labels: dict[str, Any]
    key: str

    def extras(self) -> dict[str, Any]:
        """The columns a sweep adds to :func:`~comshift.sim.pool.run_one`'s row."""
        return {"cell": self.cell, "replicate": self.replicate, **self.labels, "key": self.key}


def vector_label(v: Any) -> Any:
    """A sweep table's cell for an axis value: a vector as text ``[22, 22, 80]``."""
    return "[" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + "]" \
        if isinstance(v, list) else v


def run_key(index: int, overrides: Mapping[str, Any], seed: int) -> str:
    """The identity of a run: a hash of its index, overrides and seed (resume skips matches)."""
    text = json.dumps([index, sorted(overrides.items()), seed], sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepDef:
    """A resolved sweep: everything needed to list its runs again (``sweep.json``)."""

    scenario: str
    axes: tuple[Axis, ...]
    draws: tuple[Draw, ...] = ()
    sets: dict[str, Any] = field(default_factory=dict)
    set_texts: tuple[str, ...] = ()
    seeds: int = 1
    seed0: int = 0
    draw_seed: int = 0
    engine: str = "mujoco"
    params_file: str | None = None
    steady_phase: str = ""
    k_t: float = 1.0
    scenario_hash: str = ""
    title: str = ""
    plot: dict[str, str] = field(default_factory=dict)
    controller: str | None = None
    allocator: str | None = None
    command: str = ""
    #: Verdict limits changed from :data:`comshift.sweep.verdict.LIMITS` (``--limit``).
    limits: dict[str, float] = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        """Number of grid cells (product of the axis lengths)."""
        return math.prod(len(a.values) for a in self.axes)

    @property
    def n_runs(self) -> int:
        """Number of runs: cells times replicates."""
        return self.n_cells * self.seeds

    @property
    def names(self) -> list[str]:
        """Column names of the axes, in order."""
        return [a.name for a in self.axes]

    def runs(self) -> list[SweepRun]:
        """Every run, numbered cell by cell (first axis slowest), replicates innermost."""
        draws_per_rep = [list(zip(self.draws, vals, strict=True)) for vals in
                         drawn_values(self.draws, self.seeds, self.draw_seed)]
        out = []
        combos = itertools.product(*(a.values for a in self.axes)) if self.axes else [()]
        for cell, combo in enumerate(combos):
            for r in range(self.seeds):
                over = dict(self.sets)
                labels: dict[str, Any] = {}
                for ax, v in zip(self.axes, combo, strict=True):
                    over[ax.key] = ax.concrete(v, self.k_t)
                    if ax.name != ax.key or isinstance(v, list):
                        labels[ax.name] = vector_label(v)
                for d, v in draws_per_rep[r]:
                    over[d.key] = apply_transform(d.transform, v, self.k_t)
                    if d.name != d.key:
                        labels[d.name] = v
                index, seed = len(out), self.seed0 + r
                spec = RunSpec(self.scenario, over, seed, self.engine, self.params_file, index,
                               self.controller, self.allocator)
                out.append(SweepRun(spec, cell, r, labels, run_key(index, over, seed)))
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``sweep.json`` content."""
        return {
            "format": FORMAT,
            "comshift_version": __version__,
            "title": self.title,
            "scenario": self.scenario,
            "scenario_hash": self.scenario_hash,
            "engine": self.engine,
            "params_file": self.params_file,
            "seeds": self.seeds,
            "seed0": self.seed0,
            "draw_seed": self.draw_seed,
            "steady_phase": self.steady_phase,
            "k_t": self.k_t,
            "n_runs": self.n_runs,
            "set_texts": list(self.set_texts),
            "sets": self.sets,
            "axes": [{"text": a.text, "name": a.name, "key": a.key, "transform": a.transform,
                      "values": list(a.values)} for a in self.axes],
            "draws": [{"text": d.text, "name": d.name, "key": d.key, "transform": d.transform,
                       "dist": d.dist, "a": d.a, "b": d.b} for d in self.draws],
            "plot": self.plot,
            "controller": self.controller,
            "allocator": self.allocator,
            "command": self.command,
            "limits": self.limits,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], source: str = "sweep.json") -> SweepDef:
        """Read back :meth:`to_json` output.

        Raises:
            ComshiftInputError: a file of another format or a missing field.
        """
        if data.get("format") != FORMAT:
            raise ComshiftInputError(
                f"{source}: format {data.get('format')!r} is not a comshift sweep (format {FORMAT})"
            )
        try:
            return cls(
                scenario=data["scenario"],
                axes=tuple(Axis(a["text"], a["name"], a["key"], a["transform"],
                                tuple(a["values"])) for a in data["axes"]),
                draws=tuple(Draw(d["text"], d["name"], d["key"], d["transform"], d["dist"],
                                 float(d["a"]), float(d["b"])) for d in data["draws"]),
                sets=dict(data["sets"]),
                set_texts=tuple(data["set_texts"]),
                seeds=int(data["seeds"]),
                seed0=int(data["seed0"]),
                draw_seed=int(data["draw_seed"]),
                engine=data["engine"],
                params_file=data["params_file"],
                steady_phase=data["steady_phase"],
                k_t=float(data["k_t"]),
                scenario_hash=data.get("scenario_hash", ""),
                title=data.get("title", ""),
                plot=dict(data.get("plot", {})),
                controller=data.get("controller"),
                allocator=data.get("allocator"),
                command=str(data.get("command", "")),
                limits=dict(data.get("limits", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ComshiftInputError(f"{source}: not a complete sweep definition ({exc})") from None


def scenario_hash(scn: Scenario) -> str:
    """A short hash of a resolved scenario (resume warns when the scenario changed)."""
    text = json.dumps(scn.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def default_steady_phase(scn: Scenario) -> str:
    """The last interaction phase pushing at a positive depth (the depth carries over).

    Raises:
        ComshiftInputError: no phase pushes.
    """
    dp: float | None = None
    best = None
    for p in scn.phases:
        if p.dp_m is not None or p.position_m is not None:
            dp = p.dp_m
        if p.mode == "interaction" and dp is not None and dp > 0:
            best = p.name
    if best is None:
        raise ComshiftInputError(
            f"scenario '{scn.name}' has no pushing phase (interaction at dp_m > 0): name the "
            "phase to report with --phase"
        )
    return best


def check_overrides(
    scenario: str, overrides: Mapping[str, Any], params_file: str | None, engine: str
) -> Scenario:
    """Load the scenario and both parameter copies with ``overrides``; return the scenario.

    Raises:
        ComshiftInputError: any unknown key or rule violated.
    """
    from comshift.sim.setup import resolve

    return resolve(load_scenario(scenario), params_file=params_file, sets=overrides,
                   engine=engine).scenario


def _with_option(text: str, option: str, exc: ComshiftInputError) -> ComshiftInputError:
    msg = str(exc)
    return ComshiftInputError(msg if text in msg else f"{option} '{text}': {msg}")


def make_sweep(
    scenario: str,
    vary: Sequence[str],
    *,
    draws: Sequence[str] = (),
    sets: Sequence[str] = (),
    seeds: int = 1,
    draw_seed: int = 0,
    engine: str = "mujoco",
    params_file: str | None = None,
    phase: str | None = None,
    title: str = "",
    plot: Mapping[str, str] | None = None,
    controller: str | None = None,
    allocator: str | None = None,
    limits: Sequence[str] = (),
) -> SweepDef:
    """Resolve and check a sweep before anything runs.

    Args:
        scenario: bundled scenario name or YAML file.
        vary: ``KEY=START:STOP:N`` or ``KEY=V1,V2,...`` texts (the grid axes).
        draws: ``KEY=DIST:A:B`` texts (drawn per replicate).
        sets: ``KEY=VALUE`` texts fixed for every run.
        seeds: replicates per cell (seeds ``scenario.seed`` .. ``+ seeds - 1``).
        draw_seed: seed of the draws.
        engine: ``mujoco`` or ``reference``.
        params_file: platform parameter YAML or None.
        phase: the phase whose force is the steady push force (default
            :func:`default_steady_phase`).
        title: a label for plots.
        plot: ``{"x": name, "y": name, "line": name}`` defaults for the plots.
        controller: a plug-in controller ``module:Class`` (or ``file.py:Class``) for every run.
        allocator: a plug-in allocator ``module:Class`` for every run.
        limits: ``NAME=VALUE`` texts changing a verdict limit
            (:data:`comshift.sweep.verdict.LIMITS`).

    Returns:
        The definition; :meth:`SweepDef.runs` lists its runs.

    Raises:
        ComshiftInputError: bad syntax, an unknown key, a value a run would reject, or a key
            given twice; the message names the option text.
    """
    from comshift.sim.setup import ENGINES

    if engine not in ENGINES:
        raise ComshiftInputError(f"--engine {engine}: choose one of {', '.join(ENGINES)}")
    if not 1 <= seeds <= MAX_RUNS:
        raise ComshiftInputError(f"--seeds {seeds}: need 1..{MAX_RUNS} runs per cell")
    if draw_seed < 0:
        raise ComshiftInputError(f"--draw-seed {draw_seed}: must be a whole number >= 0")
    parsed = [parse_vary(text) for text in vary]  # sizes first: nothing is built for a huge grid
    n_runs = math.prod(len(v) for _, v in parsed) * seeds
    if n_runs > MAX_RUNS:
        raise ComshiftInputError(
            f"--vary/--seeds: {n_runs:.4g} runs ({' x '.join(str(len(v)) for _, v in parsed)} "
            f"cells x {seeds} seeds) is more than the limit of {MAX_RUNS}")
    from comshift.control.controller import load_plugin
    from comshift.sim.summary import command_line

    plugins = []
    for option, spec in (("--controller", controller), ("--allocator", allocator)):
        load_plugin(spec, option)  # imports now: a bad name stops the sweep before it runs
        if spec is not None and spec.rpartition(":")[0].endswith(".py"):
            mod, _, name = spec.rpartition(":")
            spec = f"{Path(mod).resolve()}:{name}"  # absolute, for the workers and --resume
        plugins.append(spec)
    if controller is not None and allocator is not None:
        raise ComshiftInputError("--controller and --allocator: give one (a plug-in controller "
                                 "does its own allocation)")
    base = load_scenario(scenario)
    if scenario not in library_names():  # a file: absolute, so --resume works from anywhere
        scenario = str(Path(scenario).resolve())
    if params_file is not None and Path(params_file).is_file():
        params_file = str(Path(params_file).resolve())
    owner: dict[str, str] = {}

    def claim(key: str, text: str) -> None:
        for k, other in owner.items():  # the same key, or a vector and one of its elements
            if k == key or key.startswith(f"{k}.") or k.startswith(f"{key}."):
                raise ComshiftInputError(f"'{text}' and '{other}' both set {min(k, key)}")
        owner[key] = text

    def claimed(name: str, text: str, option: str) -> tuple[str, str]:
        """(concrete key, transform) of ``name``, the key claimed by ``text`` of ``option``."""
        try:
            key, transform = target_key(name, base)
        except ComshiftInputError as exc:
            raise _with_option(text, option, exc) from None
        claim(key, text)
        return key, transform

    # --set: plain keys first (k_t may come from them), then thrust aliases
    fixed: dict[str, Any] = {}
    pending: list[tuple[str, str, str, Any]] = []
    for text in sets:
        name, value = parse_assignment(text)
        key, transform = claimed(name, text, "--set")
        if transform in DEFERRED:  # converted per run by resolve (the run's K_x and foam)
            fixed[name] = clean(value)
        elif transform == "identity":
            fixed[key] = clean(value)
        else:
            pending.append((text, key, transform, value))
    if params_file is not None:  # its errors are the file's, not --set's
        from comshift.params import load_params

        try:
            load_params(params_file)
        except ComshiftInputError as exc:
            raise ComshiftInputError(f"--params {exc}") from None
    try:
        base_scn = check_overrides(scenario, fixed, params_file, engine)
    except ComshiftInputError as exc:
        raise ComshiftInputError(f"--set: {exc}" if sets else str(exc)) from None
    k_t = _plant_k_t(base_scn, fixed, params_file, engine)
    for text, key, transform, value in pending:
        try:
            fixed[key] = apply_transform(transform, value, k_t)
        except ComshiftInputError as exc:
            raise _with_option(text, "--set", exc) from None

    axes = []
    for text, (name, values) in zip(vary, parsed, strict=True):
        if name in (a.name for a in axes):
            raise ComshiftInputError(f"--vary '{text}': {name} is varied twice")
        key, transform = claimed(name, text, "--vary")
        if transform in DEFERRED:  # each run gets the alias; resolve converts it
            key, transform = name, "identity"
        axes.append(Axis(text, name, key, transform, tuple(values)))
    draw_list = []
    for text in draws:
        name, dist, a, b = parse_draw(text)
        key, transform = claimed(name, text, "--draw")
        if transform in DEFERRED:
            key, transform = name, "identity"
        draw_list.append(Draw(text, name, key, transform, dist, a, b))

    # every value of every axis, the ends of every draw and the smallest and largest value it
    # really draws, alone over the fixed keys: a drawn value a run would reject stops the sweep
    drawn = drawn_values(draw_list, int(seeds), int(draw_seed))
    probes = [tuple(dict.fromkeys((*d.probes(), *(
        (min(v[i] for v in drawn), max(v[i] for v in drawn)) if drawn else ()))))
        for i, d in enumerate(draw_list)]
    for option, text, key, transform, values in (
        [("--vary", a.text, a.key, a.transform, a.values) for a in axes]
        + [("--draw", d.text, d.key, d.transform, probes[i]) for i, d in enumerate(draw_list)]
    ):
        for v in values:
            try:
                check_overrides(scenario, {**fixed, key: apply_transform(transform, v, k_t)},
                                params_file, engine)
            except ComshiftInputError as exc:
                raise _with_option(text, option, exc) from None

    steady = phase or default_steady_phase(base_scn)
    if steady not in [p.name for p in base_scn.phases]:
        raise ComshiftInputError(
            f"--phase {steady}: scenario '{base_scn.name}' has no such phase "
            f"(phases: {', '.join(p.name for p in base_scn.phases)})"
        )
    return SweepDef(
        scenario=scenario, axes=tuple(axes), draws=tuple(draw_list), sets=fixed,
        set_texts=tuple(sets), seeds=int(seeds), seed0=base_scn.seed, draw_seed=int(draw_seed),
        engine=engine, params_file=params_file, steady_phase=steady, k_t=k_t,
        scenario_hash=scenario_hash(base_scn), title=title, plot=dict(plot or {}),
        controller=plugins[0], allocator=plugins[1], command=command_line(),
        limits=parse_limits(limits),
    )


def parse_limits(texts: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` texts (``--limit``) as the verdict limits they change.

    Raises:
        ComshiftInputError: not ``NAME=VALUE``, an unknown name, a value that is not a finite
            number >= 0, or a name given twice (one line naming the text).
    """
    from comshift.sweep.verdict import check_limits

    out: dict[str, float] = {}
    for text in texts:
        name, eq, value = str(text).partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            raise ComshiftInputError(f"--limit {text}: expected NAME=VALUE")
        if name in out:
            raise ComshiftInputError(f"--limit {text}: limit {name} given twice")
        try:
            num = float(value)
        except ValueError:
            raise ComshiftInputError(f"--limit {text}: VALUE {value.strip()!r} is not a "
                                     "number") from None
        check_limits({name: num}, "--limit")
        out[name] = num
    return out


def _plant_k_t(scn: Scenario, fixed: Mapping[str, Any], params_file: str | None,
               engine: str) -> float:
    from comshift.sim.setup import resolve

    par = {k: v for k, v in fixed.items() if is_param_key(k)}
    return float(resolve(scn, params_file=params_file, sets=par,
                         engine=engine).plant_params.rotor.k_t)
