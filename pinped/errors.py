"""Exception classes. Every error a user can cause is a PinpedError with a one-line message
naming the file, the element and what was expected; the CLI prints it without a traceback."""


class PinpedError(Exception):
    """Base class of all errors pinped raises on purpose."""


class ModelError(PinpedError):
    """A model file (URDF + pinped elements) is malformed or inconsistent."""


class InputError(PinpedError):
    """A reference CSV, an option or an argument is unusable."""


class ProblemError(PinpedError):
    """A problem definition is inconsistent (bounds, node counts, unknown names)."""


class SolverError(PinpedError):
    """A solver could not run (missing optional package, bad options)."""
