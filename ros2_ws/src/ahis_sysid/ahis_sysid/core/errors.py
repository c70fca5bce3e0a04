"""Domain exceptions of the identification code (each message says what to fix).

Reading a bag raises ``ahis_sysid.bag.BagError``.
"""
from __future__ import annotations


class IdentificationError(ValueError):
    """Base class: the data cannot give the FRF or model that was asked for."""


class FrfTableError(IdentificationError):
    """An FRF table (CSV) is malformed: header, non-finite value, order of frequencies."""


class StepDataError(IdentificationError):
    """A recorded step cannot give an FRF point (too few samples, no whole period, gaps)."""


class FitError(IdentificationError):
    """A transfer-function fit is not possible (orders, too few points, bad weights)."""

