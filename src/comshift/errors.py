"""Exceptions that carry a one-line message a user can act on."""

from comshift.text import escape_controls

#: Characters of an error message (a value quoted from a hostile file cannot flood the terminal).
MAX_MESSAGE = 2000


class ComshiftInputError(ValueError):
    """Invalid user input (parameter file, scenario file, command-line value).

    The message is a single line naming the field, the value and the rule; the CLI prints it and
    exits with status 2. Line breaks in the message become spaces, any other control character
    (an escape sequence quoted from a hostile file) its escape (:func:`comshift.text.
    escape_controls`; names and keys echoed are escaped where they are quoted, with
    :func:`comshift.text.printable`), and it is cut at :data:`MAX_MESSAGE` characters.
    """

    def __init__(self, message: object = "") -> None:
        text = str(message)[: 4 * MAX_MESSAGE].replace("\r", " ").replace("\n", " ")
        text = escape_controls(text)
        if len(text) > MAX_MESSAGE:
            text = text[: MAX_MESSAGE - 3] + "..."
        super().__init__(text)


class PluginError(ComshiftInputError):
    """A user's plug-in (``--controller``, ``--allocator``) failed.

    It raised, lacks a method of its protocol or returned numbers of the wrong shape or not
    finite. The message names the plug-in, the method and what went wrong, on one line; the
    CLI prints it like any :class:`ComshiftInputError` (exit status 2).
    """


class ComshiftWarning(UserWarning):
    """A value kept that may not fit the user's vehicle (the CLI prints it as one line).

    Issued with :func:`warnings.warn`; ``comshift`` prints ``comshift: warning: ...`` on stderr
    and records the text in the run's provenance.
    """
