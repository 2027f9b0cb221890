"""boresim: a physically-based synthetic bore-inspection simulator and calibration testbed.

Units are millimetres, radians and pixels; frames and transforms follow docs/conventions.md.
Importing the package is cheap: heavy dependencies (cadquery, mitsuba) load only in the
stages that use them.
"""

__version__ = "0.1.0"
