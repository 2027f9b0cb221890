"""Benchmarks, sweeps and the end-to-end demo (docs/benchmarks.md)."""
