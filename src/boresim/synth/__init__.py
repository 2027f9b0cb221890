"""Pure-numpy synthetic data and the papers' rigs, for tests, sweeps and benchmarks.

Nothing here renders (no Mitsuba) and nothing here is read by an algorithm under test: a
generator returns observations and, separately, the exact truth they were made from.
"""
