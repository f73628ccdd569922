"""The paper's experiments (§IV) as reproducible batches: ``python -m dapcf.experiments``.

Modules: :mod:`.trajectories` (hover / circle / lemniscate references as quintic pieces),
:mod:`.tasks` (one flight = a pure function of a plain dict), :mod:`.baseline` (RotorPy's SE3
controller in our simulator), :mod:`.runner` (inline / process pool / Dask), :mod:`.batches`
(task lists and aggregation per experiment), :mod:`.report` (CSV, markdown, figures) and
:mod:`.cli` (the command line).
"""
from .batches import EXPERIMENTS, POLICIES
from .runner import Runner
from .tasks import run_task

__all__ = ["EXPERIMENTS", "POLICIES", "Runner", "run_task"]
