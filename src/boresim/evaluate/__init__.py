"""Scoring against the truth: the one place that reads a dataset's ``truth/``.

:mod:`boresim.evaluate.truth` reads it; :mod:`boresim.evaluate.score` scores the result
files the calibration and measurement commands write (camera, laser, measurement,
projector) against it. Calibration never imports this package.
"""
