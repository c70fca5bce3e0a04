"""Exceptions shared by the packages' command-line front ends."""
from __future__ import annotations


class UsageError(Exception):
    """Bad command-line use: ``ahis`` prints it with the usage, exit status 2."""
