"""The one error of a run script: bad arguments, a missing build, a node that died."""


class ExperimentError(RuntimeError):
    """Bad arguments, a missing build, a node that died: the message says which and what to do."""
