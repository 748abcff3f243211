"""What is checked before a flight: the plan's plate motion against its servo, and ``--check``.

:func:`plate_plan_problems` compares every plate goal of a plan with the plate servo that will
drive it (``plate:`` of the flight configuration) and with the supervisor's plate rules: a plan
the servo cannot follow is refused before anything arms (``comshift fly`` exits 2, one line).
For each phase that sets a plate goal (``plate_target_m``), with v the phase's plate speed
(``plate_speed_m_s``, else the controller's ``plate.speed_m_s``):

- **speed**: v <= the servo's ``speed_m_s`` (a faster plan leaves the plate behind: the
  supervisor's ``plate not following``);
- **lag**: the plate thread reads and commands the servo every :data:`PLATE_PERIOD_S`, so a plate
  moving at v is measured up to v * :data:`PLATE_LAG_PERIODS` * :data:`PLATE_PERIOD_S` behind
  its command: that must stay below the supervisor's ``plate_tolerance_m``;
- **range**: the goal inside the servo's [0, ``l_max_m``] and the supervisor's
  [``plate_min_m``, ``plate_max_m``];
- **steps**: the move from the previous goal, |delta l| / v, fits in the phase's duration (else
  the phase ends before the plate arrives), and the goal is a whole number of servo ticks within
  the tolerance (always, for any lead screw the servo configuration accepts).

:func:`run_check` is ``comshift fly PLAN --check``: one line per item, pass or fail.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from comshift.errors import ComshiftInputError
from comshift.model.push import static_push_force_n

#: The plate thread's bus period [s] (:data:`comshift.flight.plate_thread.RATE_HZ`).
PLATE_PERIOD_S = 0.05
#: Periods a measured plate may lag its command: the command waits up to one period for the
#: thread, the reading is taken one transaction after the write.
PLATE_LAG_PERIODS = 2.0


def plate_goals(plans: Sequence[Any], default_speed_m_s: float, start_m: float
                ) -> list[tuple[str, float, float, float, float]]:
    """The plan's plate goals: (phase name, previous goal [m], goal [m], speed [m/s], duration [s]).

    Only phases that set ``plate_target_m``; the speed is the phase's, else the default.
    """
    out = []
    prev = start_m
    for p in plans:
        if p.spec.plate_target_m is None:
            continue
        v = p.plate_speed if p.plate_speed is not None else default_speed_m_s
        out.append((p.spec.name, prev, float(p.plate_goal), float(v), float(p.t_end - p.t_start)))
        prev = float(p.plate_goal)
    return out


def plate_plan_problems(plans: Sequence[Any], params: Any, servo: Any, supervisor: Any,
                        start_m: float) -> list[str]:
    """Every reason the servo cannot fly the plan's plate motion (module docstring); [] if none.

    Args:
        plans: the plan's phases (:func:`comshift.sim.phases.plan_phases`).
        params: the controller's parameters (its default plate speed ``plate.speed_m_s``).
        servo: the plate servo (:class:`~comshift.flight.plate.PlateServoConfig`).
        supervisor: the supervisor's thresholds
            (:class:`~comshift.flight.supervisor.SupervisorConfig`).
        start_m: the plate position the plan starts from [m].
    """
    tol = float(supervisor.plate_tolerance_m)
    lag_s = PLATE_LAG_PERIODS * PLATE_PERIOD_S
    out = []
    for name, prev, goal, v, duration in plate_goals(plans, float(params.plate.speed_m_s),
                                                     start_m):
        where = f"phase '{name}' (plate to {goal:.3f} m at {v:g} m/s)"
        if v > servo.speed_m_s * (1.0 + 1e-9):
            out.append(f"{where}: the plate servo moves at most plate.speed_m_s = "
                       f"{servo.speed_m_s:g} m/s; slow the phase (plate_speed_m_s) or use a "
                       "faster servo")
        elif v * lag_s > tol:
            out.append(f"{where}: at this speed the measured plate lags its command by up to "
                       f"{v * lag_s * 1e3:.1f} mm ({lag_s:g} s of bus cycles), above the "
                       f"supervisor's plate_tolerance_m = {tol * 1e3:g} mm")
        if not 0.0 <= goal <= servo.l_max_m:
            out.append(f"{where}: outside the servo's range [0, {servo.l_max_m:g}] m "
                       "(plate.l_max_m)")
        if not supervisor.plate_min_m <= goal <= supervisor.plate_max_m:
            out.append(f"{where}: outside the supervisor's plate range "
                       f"[{supervisor.plate_min_m:g}, {supervisor.plate_max_m:g}] m")
        need = abs(goal - prev) / v if v > 0 else math.inf
        if need > duration + 1e-9:
            out.append(f"{where}: moving {abs(goal - prev):.3f} m takes {need:.1f} s, the "
                       f"phase lasts {duration:g} s")
        if servo.m_per_tick / 2.0 > tol:
            out.append(f"{where}: one servo tick is {servo.m_per_tick * 1e3:.3f} mm, coarser "
                       f"than the tolerance {tol * 1e3:g} mm")
    return out


def check_plate_plan(plans: Sequence[Any], params: Any, servo: Any, supervisor: Any,
                     start_m: float) -> None:
    """Refuse a plan whose plate motion the servo cannot follow (one line: the first reason).

    Raises:
        ComshiftInputError: :func:`plate_plan_problems` found a reason.
    """
    problems = plate_plan_problems(plans, params, servo, supervisor, start_m)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ComshiftInputError(f"the plan's plate motion cannot be flown with this servo: "
                                 f"{problems[0]}{more}")


@dataclass(frozen=True)
class Item:
    """One line of the pre-flight check."""

    name: str
    ok: bool
    detail: str

    def line(self) -> str:
        """``PASS name: detail`` or ``FAIL name: detail``."""
        return f"{'PASS' if self.ok else 'FAIL'}  {self.name}: {self.detail}"


def run_items(items: Sequence[tuple[str, Callable[[], tuple[bool, str]]]]) -> list[Item]:
    """Run each check; a check that raises fails with its one-line reason."""
    out = []
    for name, fn in items:
        try:
            ok, detail = fn()
        except Exception as exc:  # a check must never end the list: it fails, named
            ok, detail = False, f"{type(exc).__name__}: {exc}".splitlines()[0]
        out.append(Item(name, bool(ok), detail))
    return out


#: How long ``--check`` counts the vehicle's topics [s], once odometry came (it waits up to
#: ``wait_for_vehicle_s`` for that).
LISTEN_S = 2.0
#: Slowest rates the check accepts [Hz]: vehicle_status (PX4 publishes it at 5 Hz over DDS)
#: and esc_status (the wrench observer's rotor speeds); odometry needs two samples per
#: ``odometry_timeout_s``.
MIN_STATUS_HZ, MIN_ESC_HZ = 1.0, 10.0
#: Largest share of the vehicle's static push envelope a planned push may take.
ENVELOPE_SHARE = 0.8


def planned_pushes(plans: Sequence[Any], params: Any, wall_n_W: Any
                   ) -> list[tuple[str, float, float]]:
    """Each pushing phase's steady force: (name, force [N], largest plate position [m]).

    The impedance's stiffness K along the wall's normal in series with the foam
    (:func:`comshift.model.push.static_push_force_n`).
    """
    import numpy as np

    n = np.asarray(wall_n_W, dtype=float)
    k = float(np.asarray(params.control.K_p, dtype=float) @ (n * n))
    k_foam = float(params.contact.stiffness_n_m)
    out, plate = [], None
    for p in plans:
        start = plate if plate is not None else float(p.plate_goal)
        plate = float(p.plate_goal)
        if p.pushing():
            out.append((p.spec.name, static_push_force_n(float(p.dp), k, k_foam),
                        max(start, plate)))
    return out


def envelope_item(plans: Sequence[Any], params: Any, wall_n_W: Any) -> tuple[bool, str]:
    """The plan's pushes against the vehicle's static push envelope (no friction: the floor)."""
    from comshift.analysis.envelope import make_problem, max_push

    pushes = planned_pushes(plans, params, wall_n_W)
    if not pushes:
        return True, "the plan does not push"
    f_max: dict[float, float] = {}
    worst = None
    for name, f, l in pushes:
        if l not in f_max:
            f_max[l] = max_push(make_problem(params, l, friction=False), l, n_grid=9).f_max_n
        share = f / f_max[l] if f_max[l] > 0 else float("inf")
        if worst is None or share > worst[0]:
            worst = (share, name, f, l, f_max[l])
    share, name, f, l, fm = worst
    ok = share <= ENVELOPE_SHARE
    return ok, (f"largest share: phase '{name}' pushes {f:.1f} N at plate {l:.3f} m, the "
                f"vehicle holds at most {fm:.1f} N there ({share:.0%}; at most "
                f"{ENVELOPE_SHARE:.0%})")


def rotor_margin_item(params: Any) -> tuple[bool, str]:
    """The hover's share of the rotors' thrust (as ``check_for_flight``)."""
    import numpy as np

    from comshift.flight.config import MAX_HOVER_SHARE
    from comshift.model.wrench import thrust_coefficients

    total = float(np.sum(thrust_coefficients(params) * params.rotor.omega_max_rad_s ** 2))
    share = float(params.mass.total_kg) * float(params.gravity_m_s2) / total
    return share <= MAX_HOVER_SHARE, (f"hover takes {share:.0%} of the rotors' {total:.1f} N "
                                      f"(at most {MAX_HOVER_SHARE:.0%})")


def supervisor_item(sup: Any) -> tuple[bool, str]:
    """The supervisor's thresholds, in one line (the rules switched off named)."""
    c = sup
    off = ", ".join(c.disable) or "none"
    return True, (f"odometry {c.odometry_timeout_s:g} s, tilt {c.max_tilt_deg:g} deg, rate "
                  f"{c.max_rate_rad_s:g} rad/s, position {c.max_position_error_m:g} m, altitude "
                  f"{c.max_altitude_error_m:g} m for {c.tracking_error_s:g} s, contact lost "
                  f"{c.contact_lost_s:g} s, standoff {c.standoff_m:g} m, plate "
                  f"{c.plate_tolerance_m * 1e3:g} mm for {c.plate_stall_s:g} s in "
                  f"[{c.plate_min_m:g}, {c.plate_max_m:g}] m; rules off: {off}")


def log_folder_item(out: Any, results: Sequence[str], force: bool) -> tuple[bool, str]:
    """Whether ``out`` can take this flight's log (writable, no earlier flight unless forced)."""
    import tempfile
    from pathlib import Path

    out = Path(out)
    held = [r for r in results if (out / r).exists()]
    if held and not force:
        return False, f"{out} holds {', '.join(held)} of an earlier run (--force replaces them)"
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        return False, f"{probe} is not a folder"
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".comshift-check-"):
            pass
    except OSError as exc:
        return False, f"{probe}: cannot write ({exc.strerror or exc})"
    return True, f"{out} writable" + ("" if probe == out else f" (to be made in {probe})")


@dataclass
class TopicStats:
    """Samples of one topic seen while listening: count, last stamps (epoch us)."""

    n: int = 0
    last_sample_us: int = 0
    offsets_us: list[int] | None = None
    last: Any = None


def listen(cfg: Any, wait_s: float, seconds: float) -> tuple[dict[str, TopicStats], float]:
    """Read the vehicle's topics (nothing is written): stats, and the time measured over [s].

    Waits up to ``wait_s`` for the first odometry sample (discovery, a vehicle coming up), then
    counts every topic's samples for ``seconds``.

    Raises:
        Exception: the DDS participant cannot be made (the check names it).
    """
    import time

    from cyclonedds.sub import InvalidSample

    from comshift.flight.link import Endpoints

    names = ("vehicle_odometry", "vehicle_status", "esc_status")
    io = Endpoints(cfg, names, ())
    t_wait = time.monotonic()
    while time.monotonic() - t_wait < wait_s:
        got = [x for x in io.readers["vehicle_odometry"].take(N=64)
               if not isinstance(x, InvalidSample)]
        if got:
            break
        time.sleep(0.01)
    for name in names:  # count from now on
        io.readers[name].take(N=256)
    stats = {n: TopicStats(offsets_us=[]) for n in names}
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        for name in names:
            for x in io.readers[name].take(N=64):
                if isinstance(x, InvalidSample):
                    continue
                now = time.time_ns() // 1000
                st = stats[name]
                st.n += 1
                st.last = x
                st.last_sample_us = int(getattr(x, "timestamp_sample", 0) or x.timestamp)
                st.offsets_us.append(now - int(x.timestamp))
        time.sleep(0.005)
    return stats, time.monotonic() - t0


Check = Callable[[], tuple[bool, str]]


def topic_items(cfg: Any, sup: Any, wait_s: float, seconds: float
                ) -> list[tuple[str, Check]]:
    """The DDS and vehicle items of the check (one listen, several lines)."""
    import statistics
    import time

    state: dict[str, Any] = {}

    def dds() -> tuple[bool, str]:
        state["stats"], state["dt"] = listen(cfg, wait_s, seconds)
        return True, (f"participant on domain {cfg.resolved_domain_id()} (interfaces "
                      f"{cfg.interfaces}, namespace '{cfg.namespace}'), listened "
                      f"{state['dt']:.1f} s")

    def topic(name: str, min_hz: float, max_age_s: float, hint: str) -> Check:
        def item() -> tuple[bool, str]:
            if "stats" not in state:
                return False, "DDS not reachable"
            st = state["stats"][name]
            if st.n == 0:
                return False, f"no sample in {state['dt']:.1f} s{hint}"
            rate = st.n / state["dt"]
            age = (time.time_ns() // 1000 - st.last_sample_us) * 1e-6
            ok = rate >= min_hz and age <= max_age_s
            return ok, (f"{rate:.0f} Hz (at least {min_hz:g}), newest {age * 1e3:.0f} ms old "
                        f"(at most {max_age_s * 1e3:.0f} ms)")
        return item

    def clock() -> tuple[bool, str]:
        st = state.get("stats", {}).get("vehicle_odometry")
        if st is None or not st.offsets_us:
            return False, "no odometry to compare clocks with"
        off = statistics.median(st.offsets_us) * 1e-6
        lo, hi = -sup.odometry_max_future_s, 0.5 * sup.odometry_timeout_s
        return lo <= off <= hi, (f"odometry received {off * 1e3:+.1f} ms after its PX4 time stamp "
                                 f"(median; clock offset plus transport, in [{lo * 1e3:+g}, "
                                 f"{hi * 1e3:+g}] ms)")

    def arming() -> tuple[bool, str]:
        from comshift.flight import px4_msgs as msg

        st = state.get("stats", {}).get("vehicle_status")
        if st is None or st.last is None:
            return False, "no vehicle_status"
        s = st.last
        armed = s.arming_state == msg.ARMING_STATE_ARMED
        return not bool(s.failsafe), (f"{'armed' if armed else 'disarmed'}, nav_state "
                                      f"{s.nav_state}, PX4 failsafe "
                                      f"{'ON' if s.failsafe else 'off'}")

    t_odom = sup.odometry_timeout_s
    return [
        ("dds", dds),
        ("vehicle_odometry", topic("vehicle_odometry", 2.0 / t_odom, t_odom, "")),
        ("vehicle_status", topic("vehicle_status", MIN_STATUS_HZ, 1.0, "")),
        ("esc_status", topic("esc_status", MIN_ESC_HZ, 0.5,
                             " (rotor speeds for the wrench observer: add esc_status to PX4's "
                             "dds_topics.yaml, comshift px4-config)")),
        ("px4_clock", clock),
        ("arming", arming),
    ]


def plate_item(servo: Any, start_m: float, tol_m: float) -> tuple[bool, str]:
    """The plate servo found: its position and limits (it is brought up and left holding)."""
    if servo is None:
        return False, ("no plate: section in the flight configuration: no servo to find (the "
                       "plate would fly without feedback)")
    from comshift.flight.plate import PlateServo, PlateServoError

    p = PlateServo(servo)
    try:
        info = p.connect()
    except PlateServoError as exc:
        return False, str(exc)
    try:
        ok = abs(info.l_m - start_m) <= tol_m
        return ok, (f"model {info.model_number} on {servo.port}: l = {info.l_m:.4f} m (the plan "
                    f"starts at {start_m:.4f} m), range [0, {servo.l_max_m:g}] m, speed "
                    f"{servo.speed_m_s:g} m/s (Profile Velocity {info.profile_velocity})")
    finally:
        p.close()


def run_check(setup: Any, cfg: Any, sup: Any, servo: Any, out: Any, results: Sequence[str],
              force: bool, listen_s: float = LISTEN_S) -> list[Item]:
    """``comshift fly PLAN --check``: every item of the pre-flight check (module docstring).

    Nothing is sent to the vehicle; the plate servo is brought up and left holding where it is.
    """
    from comshift.flight.config import check_for_flight
    from comshift.sim.phases import plan_phases, wall_of

    scn, params = setup.scenario, setup.controller_params
    plans = plan_phases(scn, params.tip_x_m)
    n_W = wall_of(scn).n_W if scn.wall.enabled else [1.0, 0.0, 0.0]

    def plan() -> tuple[bool, str]:
        check_for_flight(scn, params, cfg)
        return True, (f"{scn.name}: {scn.duration_s:g} s, {len(plans)} phases at "
                      f"{scn.control_rate_hz or cfg.rate_hz:g} Hz")

    def plate_plan() -> tuple[bool, str]:
        goals = plate_goals(plans, float(params.plate.speed_m_s), scn.initial.plate_l_m)
        if servo is None:
            return False, f"{len(goals)} plate goals, no servo to check them against"
        problems = plate_plan_problems(plans, params, servo, sup, scn.initial.plate_l_m)
        if problems:
            return False, problems[0] + (f" (and {len(problems) - 1} more)"
                                         if len(problems) > 1 else "")
        return True, (f"{len(goals)} plate goals within the servo's speed, range and the "
                      "supervisor's tolerance")

    items = [("plan", plan), *topic_items(cfg, sup, cfg.wait_for_vehicle_s, listen_s),
             ("plate_servo", lambda: plate_item(servo, scn.initial.plate_l_m,
                                                sup.plate_tolerance_m)),
             ("plate_plan", plate_plan),
             ("envelope", lambda: envelope_item(plans, params, n_W)),
             ("rotor_margin", lambda: rotor_margin_item(params)),
             ("supervisor", lambda: supervisor_item(sup)),
             ("log_folder", lambda: log_folder_item(out, results, force))]
    return run_items(items)
