"""Exceptions of the vehicle model."""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: the message names the file or element and what is wrong.

    The CLI prints it as one line and exits with status 2.
    """
