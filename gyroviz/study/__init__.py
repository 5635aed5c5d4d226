"""Parameter studies on Dask: execution (`runner`), labelled results (`store`), maps (`maps`).

The grids and the quantities are numerics and live in `gyroviz.core.study`; this package adds
what needs dask.distributed, xarray and zarr (the optional ``study`` extra) and matplotlib.
"""

from gyroviz.core.study import (
    Axis,
    Solver,
    StudySpec,
    compute_batch,
    make_axis,
    parse_axis,
)

__all__ = ["Axis", "Solver", "StudySpec", "compute_batch", "make_axis", "open_results", "parse_axis", "run_study"]


def __getattr__(name):
    if name == "run_study":
        from gyroviz.study.runner import run_study

        return run_study
    if name == "open_results":
        from gyroviz.study.store import open_results

        return open_results
    raise AttributeError(name)
