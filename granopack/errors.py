"""The one exception type for a user's mistake.

`InputError` subclasses `ValueError`, so library callers can catch either; the command line
turns it into one line on stderr and exit code 2. Anything else that escapes is a bug.
"""


class InputError(ValueError):
    """Bad input: the message says what was given and what was expected."""
