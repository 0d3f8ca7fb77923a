"""Dask execution of sweeps and Monte Carlo samples (DESIGN.md: no home-made pools).

``map_chunks(func, chunks)`` evaluates ``func(chunk)`` for every chunk with Dask:
the local threaded scheduler by default (numpy/scipy release the GIL), or a
``dask.distributed`` cluster when an ``address`` is given (or the environment
variable ``OVERACTUATED_DASK_ADDRESS`` is set). Results come back in order.
Vectorise inside a chunk; use chunks, not single samples, as Dask tasks.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable


def map_chunks(func: Callable, chunks: Iterable, *, address: str | None = None,
               scheduler: str = "threads") -> list:
    """Evaluate ``func`` on each chunk with Dask and return the results in order."""
    import dask

    tasks = [dask.delayed(func)(c) for c in chunks]
    address = address or os.environ.get("OVERACTUATED_DASK_ADDRESS")
    if address:
        from dask.distributed import Client

        with Client(address) as client:
            return list(client.compute(tasks, sync=True))
    return list(dask.compute(*tasks, scheduler=scheduler))
