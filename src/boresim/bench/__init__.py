"""Benchmarks, sweeps and the end-to-end demo (DESIGN.md §1, issue 7)."""
