"""Errors a user can act on, as opposed to bugs.

:class:`UserError` is raised for bad input found after the command line was parsed (a
missing or corrupt packing file, an output folder that cannot be written or is in use by
another run, a value outside its valid range). In the demos,
:func:`fe2dem.cli.install_error_handler` prints its message as one line and exits with
code 1; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations


class UserError(ValueError):
    """Bad input: the message names the problem and, where there is one, the valid
    range. Shown as one line, without a traceback."""
