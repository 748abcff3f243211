"""Exceptions that carry a one-line message a user can act on."""


class ComshiftInputError(ValueError):
    """Invalid user input (parameter file, scenario file, command-line value).

    The message is a single line naming the field, the value and the rule; the CLI prints it and
    exits with status 2.
    """


class ComshiftWarning(UserWarning):
    """A value kept that may not fit the user's vehicle (the CLI prints it as one line).

    Issued with :func:`warnings.warn`; ``comshift`` prints ``comshift: warning: ...`` on stderr
    and records the text in the run's provenance.
    """
