"""Errors that are the user's to fix (a bad file, parameter or launch file).

The CLI prints a :class:`UserError` as one line — ``depthpuppet: <message>`` — and exits
non-zero, with no traceback. Say which file, which field (or line) and what was expected.
"""


class UserError(Exception):
    """A mistake in user input: printed as one line, exit status 2."""

    exit_code = 2
