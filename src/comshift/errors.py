"""Exceptions that carry a one-line message a user can act on."""

#: Characters of an error message (a value quoted from a hostile file cannot flood the terminal).
MAX_MESSAGE = 2000


class ComshiftInputError(ValueError):
    """Invalid user input (parameter file, scenario file, command-line value).

    The message is a single line naming the field, the value and the rule; the CLI prints it and
    exits with status 2. Line breaks in the message become spaces and it is cut at
    :data:`MAX_MESSAGE` characters.
    """

    def __init__(self, message: object = "") -> None:
        text = str(message).replace("\r", " ").replace("\n", " ")
        if len(text) > MAX_MESSAGE:
            text = text[: MAX_MESSAGE - 3] + "..."
        super().__init__(text)


class ComshiftWarning(UserWarning):
    """A value kept that may not fit the user's vehicle (the CLI prints it as one line).

    Issued with :func:`warnings.warn`; ``comshift`` prints ``comshift: warning: ...`` on stderr
    and records the text in the run's provenance.
    """
