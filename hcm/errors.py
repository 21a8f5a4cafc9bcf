"""Errors raised for bad input: they name the file, the key and what was expected."""

from __future__ import annotations

import numbers
from pathlib import Path


class HCMInputError(Exception):
    """Bad user input. The CLIs print ``str(error)`` as one line and exit with status 2.

    Subclasses whose ``__init__`` takes other arguments than the message give a ``__reduce__``,
    so that they survive pickling (they cross process boundaries in ``--workers`` runs).
    """


class FormatError(HCMInputError):
    """A file that does not follow its documented format.

    ``str()`` reads ``FILE: key 'KEY': expected EXPECTED, got GOT`` (parts omitted when unknown).
    """

    def __init__(self, file: str | Path, key: str | None, expected: str, got: str | None = None):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        parts = [self.file + ":"]
        if key is not None:
            parts.append(f"key '{key}':")
        parts.append(f"expected {expected}")
        msg = " ".join(parts)
        if got is not None:
            msg += f", got {got}"
        super().__init__(msg)

    def __reduce__(self):
        # Exception pickles as ``cls(*self.args)``, i.e. with the message alone, which this __init__
        # refuses: an error raised in a worker process would come back as a TypeError instead.
        return (type(self), (self.file, self.key, self.expected, self.got))


def seed_problem(seed: object, *, flag: str = "--seed") -> str | None:
    """The one-line complaint about a bad seed, or None. One range for every command: numpy's generators
    take no negative seed, and ``torch.manual_seed`` none from 2**64 on. numpy integers are integers."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        return f"{flag}: expected an integer in [0, 2**64), got {seed!r}"
    if not 0 <= int(seed) < 2**64:
        return f"{flag}: expected an integer in [0, 2**64), got {int(seed)}"
    return None
