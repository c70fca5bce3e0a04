"""Checks of request fields shared by the cores' validators, so each refusal has one wording."""
from __future__ import annotations

import math


def finite(name: str, value: object, error: type[Exception] = ValueError) -> float:
    """``value`` as a float, refused unless it is a finite number.

    Parameters
    ----------
    name : str
        Field name, quoted in the refusal.
    value : object
        What the caller was given (a number, or anything ``float()`` may convert).
    error : type of Exception
        The caller's own error type, raised with the reason.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    error
        ``"NAME must be a number, got …"`` or ``"NAME must be finite, got …"``.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {value!r}")
    return v
