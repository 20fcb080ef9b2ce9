"""The one error type for bad input from a user: a scenario file or field, a command-line option,
a connection URL, a log file. The CLI prints it as one line and exits with code 2; any other
exception is a bug and is reported as one."""


class InputError(ValueError):
    """Bad input: the message names the file, field or option and what is wrong, in one line."""
