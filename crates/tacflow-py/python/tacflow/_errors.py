"""tacflow's exception classes (raised by the Rust extension with the Rust error's message)."""


class TacflowError(RuntimeError):
    """Any error from tacflow; the message carries the Rust error and its source chain."""


class InvalidInputError(TacflowError, ValueError):
    """A wrong array (type, dtype, shape, size), value, or an image that is not a usable frame.

    Also a ``ValueError``: ``except ValueError`` catches bad input.
    """


class SourceError(TacflowError, OSError):
    """A file, folder or device that cannot be read. Also an ``OSError``."""
