"""The bag package's one exception family (each message names the file and says what to do)."""
from __future__ import annotations


class BagError(Exception):
    """A bag cannot be written, read or repaired, or lacks the topic/field/markers asked for."""


class BagExistsError(BagError):
    """The bag directory already exists (bags are never overwritten)."""
