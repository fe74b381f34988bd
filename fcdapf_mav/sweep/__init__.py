"""Sweeps: thousands of generated scenarios x algorithms on the offline simulator, on Dask.

* ``spec`` -- the sweep spec (YAML) and its run keys;
* ``generator`` -- seeded, valid scenarios with their lower bounds;
* ``task`` -- one run on a worker -> one flat row;
* ``store`` -- Parquet parts with provenance, resume;
* ``engine`` -- the Dask client loop (local cluster or ``--scheduler``);
* ``report`` -- ``docs/sweep.md`` and its figures from the Parquet;
* ``cli`` -- ``fcdapf-sweep run | report | scenario``.

Heavy imports (dask, the planner) happen inside the functions that need them.
"""

from fcdapf_mav.sweep.errors import GeneratorError, OutputDirError, SweepError, SweepSpecError
from fcdapf_mav.sweep.spec import RunKey, SweepSpec, load_spec, spec_from_mapping

__all__ = [
    "GeneratorError",
    "OutputDirError",
    "RunKey",
    "SweepError",
    "SweepSpec",
    "SweepSpecError",
    "load_spec",
    "spec_from_mapping",
]
