"""The error of a scene or frame that cannot be rendered."""

from __future__ import annotations


class RenderError(ValueError):
    """A scene or frame that cannot be imaged (camera in the wall, sheet missing the wall)."""
