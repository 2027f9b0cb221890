"""The exceptions the command line turns into exit codes (see :mod:`boresim.cli`).

Stages, workflows and commands raise them; :func:`boresim.cli.main` reports each in one
line, without a traceback.
"""

from __future__ import annotations


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit code 2."""


class StageFailure(Exception):
    """A stage ran and failed for a stated reason: one line, exit code 1."""


class DatasetError(ValueError):
    """A dataset is missing, incomplete or not of this layout (the message says which)."""
