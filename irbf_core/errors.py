"""The one exception type the project raises for bad input.

Every message is one line that names the file or object at fault and what is wrong with it, so
the CLI and the editor can show it as it is, without a traceback.
"""


class IRBFError(ValueError):
    """Bad input or an impossible request, with a one-line message for the user."""


class Cancelled(RuntimeError):
    """A long computation was cancelled through its progress callback."""
