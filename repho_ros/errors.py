"""Errors for bad input: one clear message naming the source, the key and the problem."""

from __future__ import annotations


class RephoError(Exception):
    """Base class of the project's errors."""


class InputError(RephoError, ValueError):
    """Bad input data.

    Args:
        source: the file, topic or object the data came from.
        problem: what is wrong, in a sentence.
        key: the field or key inside the source, if any.
    """

    def __init__(self, source: str, problem: str, key: str | None = None):
        self.source, self.problem, self.key = str(source), problem, key
        where = f"{self.source}" + (f" [{key}]" if key else "")
        super().__init__(f"{where}: {problem}")


class UnknownObjectError(InputError):
    """An object name with no template."""
