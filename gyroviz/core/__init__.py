"""Numerical core: plain arrays and small dataclasses.

It imports numpy, scipy and numba only (never rerun, mcap or trimesh, checked by a test),
so it can be tested, benchmarked and reused on its own.
"""
