"""The exceptions nsp raises. Every fault of a call's input is a
``ModelError`` (a ``ValueError``) naming the JSON path or argument at
fault, except an argument of the wrong type (``None`` or a number for a
path, a masked or complex array for node values, a float for ``shards``),
which raises ``TypeError`` naming the argument; nothing nsp does crashes
the interpreter."""


class NspError(Exception):
    """Base class of every nsp exception."""


class ModelError(NspError, ValueError):
    """A model, argument or name that nsp refuses.

    ``path`` is the JSON path (``"areas[1].neuron.decay"``) or the argument
    (``"record"``, ``"area"``) at fault; ``str(e)`` is the whole message.
    """

    def __init__(self, message, path=""):
        super().__init__(message)
        self.path = path


class SimulationError(NspError):
    """A fault while growing or running: an engine, a device, a file."""


class CheckpointError(NspError):
    """A checkpoint that cannot be read, does not fit, or cannot be written."""


class InternalError(NspError):
    """A bug in nsp (a Rust panic caught at the boundary); please report it."""
