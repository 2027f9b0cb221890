"""Calibration and measurement on observations: what a real rig gives (images, recorded
metadata, the nominal rig, earlier results), never the truth (docs/calibration.md).

One package per capability:

- :mod:`boresim.calib.camera` — camera calibration: Zhang, Tsai, the OpenCV peer, corner
  detection, the lens model, reading a camera dataset or a folder of images.
- :mod:`boresim.calib.stripe` — laser-stripe centres (Steger, centroid, Gaussian fits) and
  their Cramér–Rao bounds.
- :mod:`boresim.calib.laser` — the light plane by cross-ratio (step-target dots in
  :mod:`boresim.calib.laser.dots`) and the groove depth relation.
- :mod:`boresim.calib.fringe` — phase-shifting decoding: wrapped phase, Gray code,
  unwrapping, camera–projector correspondence.
- :mod:`boresim.calib.projector` — projector calibration from phase maps, stereo, and
  triangulation of point clouds.
- :mod:`boresim.calib.measure` — measurement with a calibrated rig: groove depths on the
  calibration cylinder, the rifled bore's profile, wear and defects.

Every step returns a result or a falsy :class:`boresim.calib.failure.Failure` with a reason.
Nothing here imports ``render``, mitsuba or the truth.
"""
