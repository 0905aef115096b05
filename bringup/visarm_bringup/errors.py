"""The command line's user errors."""


class UsageError(Exception):
    """A user mistake: printed as one line, exit code 2."""
