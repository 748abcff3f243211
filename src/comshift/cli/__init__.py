"""The ``comshift`` command line: a thin layer over the library.

Each sub-command module exposes ``register(subparsers)``, which adds its parser and sets
``func(args) -> int`` as the handler. Invalid input raises :class:`ComshiftInputError`, printed as
one line with exit status 2. SIGINT and SIGTERM stop a command once and keep what it did
(:mod:`comshift.sim.interrupts`); the exit status is then 130.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from comshift import __version__
from comshift.errors import ComshiftInputError


class Parser(argparse.ArgumentParser):
    """An argument parser whose epilog may be made when the help is shown.

    A sub-command sets ``epilog_fn`` (a callable returning the text) where the epilog needs
    heavy imports, so that ``comshift --help`` and parsing stay fast.
    """

    epilog_fn = None

    def format_help(self) -> str:
        """The help text, with the epilog of ``epilog_fn`` where one is set."""
        if self.epilog_fn is not None:
            self.epilog = self.epilog_fn()
        return super().format_help()


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every sub-command registered."""
    from comshift.cli import (
        analyze,
        bench,
        dds_security,
        faults,
        flight,
        mujoco_cmds,
        params,
        plot,
        px4_config,
        reproduce,
        scenarios,
        simulate,
        sweep,
    )

    parser = Parser(
        prog="comshift",
        description=(
            "Model, control, simulate and analyse aerial manipulators whose centre of mass moves "
            "in flight (Hui et al., dynamic-CoM octocopter)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"comshift {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in (params, analyze, simulate, plot, reproduce, mujoco_cmds, scenarios, sweep, bench,
                   faults, flight, dds_security, px4_config):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``comshift`` console script; returns the exit status."""
    from comshift.sim import interrupts

    parser = build_parser()
    args = parser.parse_args(argv)
    _show_warnings_as_lines()
    try:
        with interrupts.stop_signals():  # SIGINT and SIGTERM stop once and keep what was done
            rc = int(args.func(args) or 0)
            return 130 if interrupts.stop_requested() else rc
    except ComshiftInputError as exc:
        print(f"comshift: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("comshift: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `comshift analyze wrench | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a disk full, a folder removed under a run: one line, not a trace
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"comshift: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1


def console() -> None:
    """The ``comshift`` command (and ``python -m comshift``): :func:`main`, then exit with it.

    A command stopped by a signal (status 130) has written what it kept; a further Ctrl-C while
    the interpreter shuts down (pool workers reaped, threads ended) could only turn that exit
    into a death by SIGINT, so SIGINT is ignored from then on.
    """
    import signal

    rc = main()
    if rc == 130:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(rc)


def _show_warnings_as_lines() -> None:
    """Print :class:`~comshift.errors.ComshiftWarning` as ``comshift: warning: ...``, once each."""
    import warnings

    from comshift.errors import ComshiftWarning

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
        if issubclass(category, ComshiftWarning):
            print(f"comshift: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    warnings.simplefilter("once", ComshiftWarning)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
