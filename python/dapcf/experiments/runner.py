"""Runs a list of task dicts: inline, on a local process pool or on a Dask cluster.

Every task is a pure function of its dict (:func:`dapcf.experiments.tasks.run_task`), so the
results, returned in task order, are the same whichever runs them. Identical tasks (shared
between experiments, e.g. the adaptive tunnel flights of ``tunnels`` and ``ablation``) fly once.
A tqdm progress bar goes to stderr.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
from typing import Any, Callable, Mapping, Optional, Sequence

from .tasks import run_task, task_key


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


class Runner:
    """Executes tasks; ``workers`` processes locally, or on the Dask scheduler at ``scheduler``."""

    def __init__(self, workers: Optional[int] = None, scheduler: Optional[str] = None, progress: bool = True,
                 task_fn: Callable[[Mapping[str, Any]], dict] = run_task):
        self.workers = default_workers() if workers is None else int(workers)
        self.scheduler = scheduler
        self.progress = progress
        self.task_fn = task_fn
        self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def _dask(self):
        if self._client is None:
            from dask.distributed import Client

            self._client = Client(self.scheduler, timeout="20s")
        return self._client

    def run(self, specs: Sequence[Mapping[str, Any]], desc: str = "flights") -> list:
        """Results of ``specs`` in order. Identical tasks are flown once; ``series`` /
        ``reference`` outputs are produced when any copy asks for them."""
        unique: dict = {}
        order = []
        for s in specs:
            k = task_key(s)
            if k not in unique:
                unique[k] = dict(s)
            else:
                for flag in ("series", "reference"):
                    if s.get(flag):
                        unique[k][flag] = True
            order.append(k)
        keys = list(unique)
        todo = [unique[k] for k in keys]
        done = self._execute(todo, desc)
        by_key = dict(zip(keys, done))
        return [by_key[k] for k in order]

    def _execute(self, todo: list, desc: str) -> list:
        bar = None
        if self.progress and todo:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc=desc, unit="flight", file=sys.stderr, leave=False)
        results: list = [None] * len(todo)
        try:
            if self.scheduler:
                from dask.distributed import as_completed

                client = self._dask()
                futures = client.map(self.task_fn, todo, pure=False)
                index = {f.key: i for i, f in enumerate(futures)}
                for fut in as_completed(futures):
                    results[index[fut.key]] = fut.result()
                    if bar is not None:
                        bar.update(1)
            elif self.workers <= 1 or len(todo) <= 1:
                for i, spec in enumerate(todo):
                    results[i] = self.task_fn(spec)
                    if bar is not None:
                        bar.update(1)
            else:
                ctx = mp.get_context("spawn")
                with cf.ProcessPoolExecutor(max_workers=min(self.workers, len(todo)), mp_context=ctx) as pool:
                    futures = {pool.submit(self.task_fn, spec): i for i, spec in enumerate(todo)}
                    for fut in cf.as_completed(futures):
                        results[futures[fut]] = fut.result()
                        if bar is not None:
                            bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return results
