"""Errors a user can cause: reported as one line with exit status 2, never a traceback."""


class UserError(Exception):
    """A bad input (file, scenario key, CLI flag).

    The message is one line that names the place and what was expected, e.g.
    ``observer.alpha[1]: must be in (0, 1), got 1.2``.
    """

    exit_code = 2
