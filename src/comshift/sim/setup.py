"""A run's setup: the scenario, the plant's and the controller's parameter copies, the engine.

:func:`resolve` builds the two parameter copies (so model error can be studied: a scenario or an
override may change one copy only); :func:`make_plant` builds the engine's plant at the
scenario's initial state.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from comshift.errors import ComshiftInputError, ComshiftWarning
from comshift.model.push import push_stiffnesses, set_point_depth_m
from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import PlatformParams, load_params, with_overrides
from comshift.scenarios.keys import (
    DEFERRED,
    TARGET_FORCE_N,
    apply_transform,
    clean,
    concrete_sets,
    with_sets,
)
from comshift.scenarios.load import load_scenario
from comshift.scenarios.schema import Scenario
from comshift.sim.engines import ENGINES
from comshift.sim.phases import wall_of
from comshift.sim.state import InitialState
from comshift.text import printable


@dataclass(frozen=True, slots=True)
class RunSetup:
    """Everything a run needs, resolved: the two parameter copies, the scenario, the engine.

    Attributes:
        scenario: the scenario with the scenario keys of ``sets`` applied.
        plant_params: the plant's parameter copy.
        controller_params: the controller's parameter copy.
        engine: ``mujoco`` or ``reference``.
        seed: the noise seed.
        params_file: the parameter file it was resolved with (absolute), or None.
        sets: the keys it was resolved with, as given (provenance).
        controller: a plug-in controller factory
            (:class:`~comshift.control.controller.ControllerPlugin`) or None: the compiled law.
        allocator: a plug-in allocator factory
            (:class:`~comshift.control.allocation.AllocatorPlugin`) or None: the scenario's.
        controller_name: ``module:Class`` of the plug-in controller, or "" (provenance).
        allocator_name: ``module:Class`` of the plug-in allocator, or "" (provenance).
        warnings: the parameter warnings issued while resolving (provenance).
        derived: scenario keys computed from an alias that needs the resolved parameters
            (``target_force``: ``{"phases.4.dp_m": dp}``, dp = f (1 / K_x + 1 / k) [m]).
    """

    scenario: Scenario
    plant_params: PlatformParams
    controller_params: PlatformParams
    engine: str
    seed: int
    params_file: str | None = None
    sets: Mapping[str, Any] = field(default_factory=dict)
    controller: Any = None
    allocator: Any = None
    controller_name: str = ""
    allocator_name: str = ""
    warnings: tuple[str, ...] = ()
    derived: Mapping[str, Any] = field(default_factory=dict)


def check_setup(setup: Any, where: str) -> RunSetup:
    """``setup`` if it is a :class:`RunSetup`, else a one-line error (an API argument's type).

    The check of every public entry point that takes a setup (:func:`comshift.sim.run.run`,
    :class:`comshift.sim.fleet.Fleet`).

    Raises:
        ComshiftInputError: ``where: setup must be a RunSetup (comshift.resolve), not a X``.
    """
    if not isinstance(setup, RunSetup):
        raise ComshiftInputError(f"{where}: setup must be a RunSetup (comshift.resolve), not a "
                                 f"{type(setup).__name__}")
    return setup


def check_whole(value: Any, where: str, lo: int, hi: int, why: str = "") -> int:
    """``value`` if it is a whole number in [lo, hi] (not a bool), else a one-line error."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        rule = f"a whole number in [{lo}, {hi}]" + (f" ({why})" if why else "")
        raise ComshiftInputError(f"{where} = {printable(repr(value), 60)}: must be {rule}")
    return int(value)


def check_real(value: Any, where: str, lo: float, hi: float, why: str = "") -> float:
    """``value`` if it is a finite real number in [lo, hi] (not a bool), else a one-line error."""
    ok = (not isinstance(value, bool) and isinstance(value, int | float | np.floating | np.integer)
          and math.isfinite(float(value)) and lo <= float(value) <= hi)
    if not ok:
        rule = f"a finite number in [{lo:g}, {hi:g}]" + (f" ({why})" if why else "")
        raise ComshiftInputError(f"{where} = {printable(repr(value), 60)}: must be {rule}")
    return float(value)


def control_steps(setup: RunSetup) -> int:
    """Control steps of a setup's run (its log rows): duration x control rate."""
    rate = setup.scenario.control_rate_hz or setup.controller_params.control.rate_hz
    return round(setup.scenario.duration_s * rate)


#: Largest seed of a generator (numpy accepts any non-negative int; 2^63 keeps it one word).
MAX_SEED = 2**63 - 1


def resolve(
    scenario: Scenario | str | Path,
    *,
    params_file: str | Path | None = None,
    sets: Mapping[str, Any] | None = None,
    engine: str = ENGINES[0],
    seed: int | None = None,
    controller: Any = None,
    allocator: Any = None,
) -> RunSetup:
    """Build the plant's and the controller's parameter copies for a scenario.

    Args:
        scenario: the scenario, or a bundled scenario's name or a scenario YAML file's path
            (loaded with :func:`~comshift.scenarios.load.load_scenario`: ``resolve("push")``).
        params_file: platform parameter YAML (partial, over the bundled default) or None.
        sets: keys of :mod:`comshift.scenarios.keys` and their values: scenario keys
            (``phases.hold.dp_m``), parameter keys (``params.X`` both copies, ``plant.X`` or
            ``controller.X`` one copy) or aliases (``thrust_max``, ``friction``, ...).
        engine: one of :data:`ENGINES`.
        seed: noise seed; None takes the scenario's.
        controller: a user's controller instead of the compiled law: a factory
            ``factory(params, plate_requires_contact=...)`` (a class), or its ``module:Class``
            or ``path/file.py:Class`` text; it must implement
            :class:`~comshift.control.controller.ControllerPlugin`.
        allocator: a user's allocator for the steps whose pseudo-inverse solution leaves the
            rotor box: ``factory(params)`` or its ``module:Class`` text, implementing
            :class:`~comshift.control.allocation.AllocatorPlugin`.

    Parameter order: default, ``params_file``, the scenario's ``params`` (both copies), its
    ``plant`` or ``controller`` (one copy), then ``sets``.

    Raises:
        ComshiftInputError: an unknown scenario name, an unknown engine, a bad key or an
            invalid value.
    """
    if isinstance(scenario, str | Path):
        scenario = load_scenario(str(scenario))
    elif not isinstance(scenario, Scenario):
        raise ComshiftInputError(f"resolve: scenario must be a Scenario, a bundled scenario's "
                                 f"name or a YAML path, not a {type(scenario).__name__}")
    from comshift.params.load import check_keyed, check_path_arg

    check_path_arg(params_file, "resolve params_file")
    sets = check_keyed(sets, "resolve sets")
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ComshiftInputError(f"--engine {engine}: choose one of {', '.join(ENGINES)}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                             or not 0 <= seed <= MAX_SEED):
        raise ComshiftInputError(f"--seed {printable(repr(seed), 60)}: must be a whole number "
                                 f"in [0, 2^63 - 1]")
    keyed = concrete_sets(scenario, sets or {})
    scenario = with_sets(scenario, keyed.scenario)
    both, plant, ctrl = dict(scenario.params), dict(scenario.plant), dict(scenario.controller)
    copies = {"params": both, "plant": plant, "controller": ctrl}

    def put(key: str, value: Any) -> None:
        head, _, rest = key.partition(".")
        if not rest:
            raise ComshiftInputError(
                f"override '{key}': parameter keys start with params., plant. or controller."
            )
        copies[head][rest] = value

    for key, value in keyed.params.items():
        put(key, value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ComshiftWarning)
        plant_params = load_params(params_file, {**both, **plant})
        in_plant = [c for c in keyed.converted if c[1] not in DEFERRED]
        if in_plant:  # aliases in the plant's units (thrust_max: sqrt(T / k_t))
            for key, transform, value in in_plant:
                put(key, apply_transform(transform, value, plant_params.rotor.k_t))
            plant_params = load_params(params_file, {**both, **plant})
        ctrl_params = load_params(params_file, {**both, **ctrl})
    derived: dict[str, Any] = {}
    for key, transform, value in keyed.converted:
        if transform == "dp_from_force":  # f = K_x dp / (1 + K_x / k): the run's K_x and foam
            if key in keyed.scenario:
                raise ComshiftInputError(f"target_force and {key} (or dp) both set {key}; "
                                         "give one")
            k_x, k_foam = push_stiffnesses(ctrl_params, plant_params,
                                           scenario.wall.stiffness_n_m)
            derived[key] = depth_from_force(value, k_x, k_foam)
    if derived:
        scenario = with_sets(scenario, derived)
    said = tuple(dict.fromkeys(str(w.message) for w in caught
                               if issubclass(w.category, ComshiftWarning)))
    for text in said:
        warnings.warn(text, ComshiftWarning, stacklevel=2)
    _check_plate(scenario, ctrl_params)
    _check_plate_time(scenario, ctrl_params)
    check_run_size(scenario, plant_params, ctrl_params)
    check_feasible(scenario, plant_params)
    if controller is not None and allocator is not None:
        raise ComshiftInputError("--controller and --allocator: give one (a plug-in controller "
                                 "does its own allocation)")
    from comshift.control.controller import load_plugin

    c_factory, c_name = load_plugin(controller, "--controller")
    a_factory, a_name = load_plugin(allocator, "--allocator")
    pfile = None if params_file is None else str(Path(params_file).resolve())
    return RunSetup(scenario, plant_params, ctrl_params, engine,
                    scenario.seed if seed is None else seed, pfile, dict(sets or {}),
                    c_factory, a_factory, c_name, a_name, said, derived)


def depth_from_force(value: Any, k_x_n_m: float, k_foam_n_m: float) -> float:
    """The set-point depth [m] of a ``target_force`` value [N] (12 significant digits).

    dp = f (1 / K_x + 1 / k): :func:`comshift.model.push.set_point_depth_m`.

    Raises:
        ComshiftInputError: not a positive number of at most
            :data:`~comshift.scenarios.keys.TARGET_FORCE_N`.
    """
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or not 0 < value <= TARGET_FORCE_N:
        raise ComshiftInputError(f"target_force = {printable(repr(value), 60)}: must be a "
                                 f"positive number of at most {TARGET_FORCE_N:g} [N]")
    return clean(set_point_depth_m(float(value), k_x_n_m, k_foam_n_m))


def derived_notes(setup: RunSetup) -> list[str]:
    """One line per scenario key an alias computed (``target_force``'s dp), for the terminal."""
    out = []
    over = setup.sets or {}
    for key, dp in (setup.derived or {}).items():
        k_x, k_foam = push_stiffnesses(setup.controller_params, setup.plant_params,
                                       setup.scenario.wall.stiffness_n_m)
        out.append(f"target_force = {over.get('target_force')!s} N -> {key} = {dp:.4g} m "
                   f"(dp = f (1/K_x + 1/k), K_x = {k_x:g} N/m, foam k = {k_foam:g} N/m)")
    return out


def setup_from_provenance(prov: Mapping[str, Any]) -> RunSetup:
    """The setup a run's ``summary.json`` ``provenance`` records, to run it again.

    The resolved scenario and both parameter copies are read back as recorded (no file is
    read again; a changed parameter file does not change the rerun), with the recorded engine,
    seed and plug-ins (imported again by name).

    Args:
        prov: ``summary["provenance"]`` (:func:`comshift.sim.summary.provenance`).

    Raises:
        ComshiftInputError: a provenance record that is incomplete or no longer valid.
    """
    from comshift.params.load import check_keyed, validate
    from comshift.params.schema import PlatformParams

    if not isinstance(prov, Mapping):
        raise ComshiftInputError(f"provenance: must be a mapping (summary.json's "
                                 f"\"provenance\"), not a {type(prov).__name__}")
    try:
        scn = validate(Scenario, prov["scenario"], "provenance: scenario")
        plant = validate(PlatformParams, prov["plant_params"], "provenance: plant_params")
        ctrl = validate(PlatformParams, prov["controller_params"],
                        "provenance: controller_params")
        engine, seed = prov["engine"], prov["seed"]
        c_name, a_name = prov.get("controller") or "", prov.get("allocator") or ""
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ComshiftInputError):
            raise
        raise ComshiftInputError(f"provenance: incomplete record (missing "
                                 f"{printable(exc)})") from None
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ComshiftInputError(f"provenance: engine = {printable(repr(engine))}: must be one "
                                 f"of {', '.join(ENGINES)}")
    seed = check_whole(seed, "provenance: seed", 0, MAX_SEED)
    for what, name in (("controller", c_name), ("allocator", a_name)):
        if not isinstance(name, str):
            raise ComshiftInputError(f"provenance: {what} = {printable(repr(name))}: must be "
                                     "text (module:Class) or empty")
    check_keyed(prov.get("overrides"), "provenance: overrides")
    if prov.get("params_file") is not None and not isinstance(prov["params_file"], str):
        raise ComshiftInputError("provenance: params_file must be text or null")
    # a tampered record is checked like a new run: sizes and feasibility before any work
    _check_plate(scn, ctrl)
    check_run_size(scn, plant, ctrl)
    check_feasible(scn, plant)
    from comshift.control.controller import load_plugin

    c_factory, c_name = load_plugin(c_name if ":" in c_name else None, "provenance controller")
    a_factory, a_name = load_plugin(a_name if ":" in a_name else None, "provenance allocator")
    return RunSetup(scn, plant, ctrl, engine, seed, prov.get("params_file"),
                    dict(prov.get("overrides") or {}), c_factory, a_factory, c_name, a_name)


def _check_plate(scenario: Scenario, params: PlatformParams) -> None:
    """Plate positions beyond the controller's plate limit are errors, not silent clamps.

    Raises:
        ComshiftInputError: a phase's ``plate_target_m`` or ``initial.plate_l_m`` beyond
            min(plate.operational_max_m, L m / m_S) (the CoM between the rotor rows).
    """
    from comshift.control.law import plate_limit_m

    lim = plate_limit_m(params)
    where = [("initial.plate_l_m", scenario.initial.plate_l_m)] + [
        (f"phase '{p.name}': plate_target_m", p.plate_target_m) for p in scenario.phases]
    for name, value in where:
        if value is not None and value > lim + 1e-12:
            raise ComshiftInputError(
                f"scenario '{scenario.name}': {name} = {value} m is beyond the plate limit "
                f"{lim:.4g} m (plate.operational_max_m, and d = (m_S/m) l <= L)")


def _check_plate_time(scenario: Scenario, params: PlatformParams) -> None:
    """A phase that moves the plate must last long enough for the travel it commands.

    The plate goal of a phase is reached at the phase's plate speed (``plate_speed_m_s``, else
    the controller's ``plate.speed_m_s``) from the previous goal; a phase shorter than
    travel / speed would leave the plate moving into the next phase.

    Raises:
        ComshiftInputError: naming the phase, the travel, the speed and the time it needs.
    """
    goal = scenario.initial.plate_l_m
    for ph in scenario.phases:
        if ph.plate_target_m is None:
            continue
        travel = abs(ph.plate_target_m - goal)
        goal = ph.plate_target_m
        if travel == 0.0:
            continue
        if ph.mode != "interaction":
            raise ComshiftInputError(
                f"scenario '{scenario.name}': phase '{ph.name}' moves the plate "
                f"{travel:.4g} m in {ph.mode} mode; the plate moves only in interaction phases")
        speed = ph.plate_speed_m_s or params.plate.speed_m_s
        need = travel / speed
        if need > ph.duration_s * (1.0 + 1e-9):
            raise ComshiftInputError(
                f"scenario '{scenario.name}': phase '{ph.name}' is too short for its plate "
                f"travel: {travel:.4g} m at {speed:.4g} m/s needs {need:.4g} s, duration_s = "
                f"{ph.duration_s:g} (lengthen the phase or raise plate_speed_m_s to "
                f"{travel / ph.duration_s:.4g} m/s)")


#: Most log rows of one run (control steps): about 1.5 GB of log in memory [rows].
MAX_LOG_ROWS = 2_000_000
#: Most physics steps per control step.
MAX_SUBSTEPS = 1000
#: Most samples a sensor's delay line may hold (latency x rate).
MAX_DELAY_SAMPLES = 1_000_000
#: A phase may move the plate at most this many times the plant's lead-screw speed
#: (``plate.speed_m_s``): 1 m/s with the paper's 1 mm/s. Assumed: the bundled fast forms use up to
#: 50 times the paper's speed and the shortened smoke runs of ``reproduce`` up to 450 times.
PLATE_SPEED_FACTOR = 1000.0


def check_run_size(scenario: Scenario, plant: PlatformParams, ctrl: PlatformParams) -> None:
    """Refuse a run whose size would exhaust memory, before anything is allocated.

    Rules: log rows (duration x control rate) at most :data:`MAX_LOG_ROWS`; physics steps per
    control step at most :data:`MAX_SUBSTEPS`; each sensor's latency shorter than the run (a
    controller that never sees a measurement flies blind, and used to end "complete") and its
    delay line (latency x rate) at most :data:`MAX_DELAY_SAMPLES` samples.

    Raises:
        ComshiftInputError: one line naming the field, its value and the limit.
    """
    name = scenario.name
    rate = scenario.control_rate_hz or ctrl.control.rate_hz
    duration = scenario.duration_s
    rows = duration * rate
    if not rows <= MAX_LOG_ROWS:
        raise ComshiftInputError(
            f"scenario '{name}': duration {duration:.6g} s at the control rate {rate:g} Hz is "
            f"{rows:.4g} log rows, more than the limit of {MAX_LOG_ROWS} (shorten the phases' "
            "duration_s)")
    if scenario.physics_rate_hz > MAX_SUBSTEPS * rate:
        raise ComshiftInputError(
            f"scenario '{name}': physics_rate_hz = {scenario.physics_rate_hz:g} is more than "
            f"{MAX_SUBSTEPS} physics steps per control step at {rate:g} Hz")
    for ph in scenario.phases:  # a phase without a control step is not run at all
        if ph.duration_s * rate < 1.0 - 1e-9:
            raise ComshiftInputError(
                f"scenario '{name}': phase '{ph.name}': duration_s = {ph.duration_s:g} is "
                f"shorter than one control period at {rate:g} Hz ({1.0 / rate:.4g} s): nothing "
                "of it would run")
    for ch_name in type(plant.sensors).model_fields:
        ch = getattr(plant.sensors, ch_name)
        latency, ch_rate = getattr(ch, "latency_s", None), getattr(ch, "rate_hz", None)
        if latency is None:
            continue
        if latency >= duration:
            raise ComshiftInputError(
                f"scenario '{name}': sensors.{ch_name}.latency_s = {latency:g} s is not shorter "
                f"than the run ({duration:g} s): the controller would never see a measurement")
        if ch_rate is not None and latency * ch_rate > MAX_DELAY_SAMPLES:
            raise ComshiftInputError(
                f"scenario '{name}': sensors.{ch_name}: latency_s x rate_hz = "
                f"{latency * ch_rate:.4g} samples in flight, more than {MAX_DELAY_SAMPLES}")


def check_feasible(scenario: Scenario, plant: PlatformParams) -> None:
    """Refuse a run the vehicle cannot fly, before it runs.

    Rules: the plant's rotors can hold level hover (:func:`~comshift.model.wrench.hover_speeds`
    within ``rotor.omega_max_rad_s``) at the initial plate position and at every plate target
    (a thrust limit below hover used to end "diverged", rotors saturated from t = 0); a phase's
    ``plate_speed_m_s`` is at most :data:`PLATE_SPEED_FACTOR` times the plant's
    ``plate.speed_m_s``.

    Raises:
        ComshiftInputError: one line naming the rule, the value and the limit.
    """
    name = scenario.name
    omega_max = plant.rotor.omega_max_rad_s
    plates = [scenario.initial.plate_l_m] + [p.plate_target_m for p in scenario.phases
                                             if p.plate_target_m is not None]
    for l_m in sorted(set(plates)):
        need = np.asarray(hover_speeds(plant, l_m), dtype=float)
        i = int(np.argmax(np.where(np.isfinite(need), need, np.inf)))
        if not need[i] <= omega_max * (1.0 + 1e-9):  # NaN and inf fail too (never pass)
            t_need = plant.rotor.k_t * need[i] ** 2
            raise ComshiftInputError(
                f"scenario '{name}': cannot hover: at plate l = {l_m:g} m rotor {i + 1} needs "
                f"{need[i]:.4g} rad/s ({t_need:.4g} N at k_t), above the plant's "
                f"rotor.omega_max_rad_s = {omega_max:.4g} (thrust limit {plant.thrust_max_n:.4g} "
                "N); raise the thrust limit or lighten the vehicle")
    top = PLATE_SPEED_FACTOR * plant.plate.speed_m_s
    for ph in scenario.phases:
        if ph.plate_speed_m_s is not None and ph.plate_speed_m_s > top * (1.0 + 1e-12):
            raise ComshiftInputError(
                f"scenario '{name}': phase '{ph.name}': plate_speed_m_s = {ph.plate_speed_m_s:g} "
                f"is above the platform's plate speed limit {top:.4g} m/s "
                f"({PLATE_SPEED_FACTOR:g} x plate.speed_m_s = {plant.plate.speed_m_s:g})")


def contact_params(setup: RunSetup) -> PlatformParams:
    """The plant's parameters with the scenario's wall contact values folded in."""
    w, pp = setup.scenario.wall, setup.plant_params
    over = {f"contact.{k}": v for k, v in (("stiffness_n_m", w.stiffness_n_m),
                                           ("damping_ns_m", w.damping_ns_m),
                                           ("friction", w.friction)) if v is not None}
    return with_overrides(pp, over) if over else pp


def initial_state(setup: RunSetup) -> InitialState:
    """The scenario's initial state (rotors at hover speed where it says ``hover``)."""
    ini = setup.scenario.initial
    pp = contact_params(setup)
    R0 = rpy_to_R(*np.radians(ini.rpy_deg))
    omega0 = hover_speeds(pp, ini.plate_l_m) if ini.hover else np.zeros(8)
    return InitialState(
        p_WB=tuple(ini.p_WB_m), q_WB=tuple(R_to_quat(R0)), v_WB_W=tuple(ini.v_WB_W_m_s),
        plate_l_m=ini.plate_l_m, omega=tuple(omega0),
    )


def make_plant(setup: RunSetup, dt: float) -> Any:
    """The plant of ``setup.engine`` at the scenario's initial state.

    Args:
        setup: the run's setup.
        dt: physics step [s].

    Returns:
        A :class:`~comshift.sim.reference.ReferencePlant` or a
        :class:`~comshift.sim.mujoco_plant.MujocoPlant`.
    """
    scn = setup.scenario
    pp = contact_params(setup)
    init = initial_state(setup)
    wall = wall_of(scn) if scn.wall.enabled else None
    if setup.engine == "mujoco":
        from comshift.sim.mujoco_plant import MujocoPlant

        return MujocoPlant(pp, dt, init, wall)
    from comshift.sim.contact import WallContact
    from comshift.sim.reference import ReferencePlant

    contact = None
    if wall is not None:
        c = pp.contact
        contact = WallContact(wall, stiffness_n_m=c.stiffness_n_m, damping_ns_m=c.damping_ns_m,
                              friction=c.friction, v_eps_m_s=scn.wall.friction_v_eps_m_s)
    return ReferencePlant(pp, dt, init, contact)
