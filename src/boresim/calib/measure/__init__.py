"""Measurement on observations with a calibrated rig: groove depths on the calibration
cylinder and the rifled bore's wear and defects."""
