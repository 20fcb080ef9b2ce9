"""The one error type for bad input from a user: a scenario file or field, a command-line option,
a connection URL, a log file. The CLI prints it as one line and exits with code 2; any other
exception is a bug and is reported as one."""


class InputError(ValueError):
    """Bad input: the message names the file, field or option and what is wrong, in one line
    (whitespace in it, a value's multi-line repr included, is folded to single spaces)."""

    def __init__(self, message="", *args):
        super().__init__(" ".join(str(message).split()), *args)


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)`` on one line and at most ``limit`` characters (an array's repr spans lines)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
