"""How many threads one run may use: the per-axle loops and the fusion's two passes.

A run uses every core by default. Where processes already share the cores (a Dask worker
per core, a job scheduler's slot) threads inside each run only compete with them, so the
run honours the conventions such environments set: ``SLIPSLIDE_THREADS``, else
``OMP_NUM_THREADS`` (which Dask sets to 1 in the worker processes it starts, for the same
reason), else the number of cores. pyarrow's own thread pool reads ``OMP_NUM_THREADS``
too.
"""

from __future__ import annotations

import os

#: Environment variables read, in this order; the first set to a whole number >= 1 rules.
VARIABLES = ("SLIPSLIDE_THREADS", "OMP_NUM_THREADS")


def available_threads() -> int:
    """Threads one run may use (see module).

    Examples
    --------
    >>> import os
    >>> os.environ["SLIPSLIDE_THREADS"] = "1"
    >>> available_threads()
    1
    >>> del os.environ["SLIPSLIDE_THREADS"]
    """
    for name in VARIABLES:
        # OMP_NUM_THREADS may list the threads of nested levels ("4,2"): the first rules
        text = os.environ.get(name, "").split(",")[0].strip()
        if text.isdigit() and int(text) >= 1:
            return int(text)
    return os.cpu_count() or 1
