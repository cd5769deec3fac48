"""The one base of every expected failure: a value, a file or a request the
project cannot work with, said in one line that names the value and what
would be right. The ``twin`` command prints such an error and exits 2; any
other exception is a bug and keeps its traceback."""

from __future__ import annotations


class TwinError(Exception):
    """An expected failure; its message is one line for the user."""


class UsageError(TwinError):
    """What was asked cannot be done as asked: an option, an output folder, a pairing."""
