"""Typed exceptions. The CLI turns each into one line on stderr and an exit code.

Exit codes: 0 ok, 1 the asset has errors or a pass failed, 2 usage or unreadable input.
"""

from __future__ import annotations


class AnimtoolError(Exception):
    """Base class of every error animtool raises on purpose.

    ``pointer`` is a JSON pointer into the glTF document (``/accessors/3``) or a path into a
    config, or ``""`` when the error is about the file as a whole.
    """

    exit_code = 1

    def __init__(self, message: str, pointer: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.pointer = pointer

    def __str__(self) -> str:
        return f"{self.message} (at {self.pointer})" if self.pointer else self.message


class InputError(AnimtoolError):
    """The input cannot be read: not glTF, truncated, out-of-range indices, missing buffers."""

    exit_code = 2


class UsageError(AnimtoolError):
    """The caller asked for something that makes no sense (bad option, unknown clip)."""

    exit_code = 2


class PassError(AnimtoolError):
    """A pass could not run on this asset."""

    exit_code = 1


class OutputError(AnimtoolError):
    """The output could not be written."""

    exit_code = 2
