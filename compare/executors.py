"""Where simulations run: local processes by default, a Dask cluster on request.

Both executors take a picklable function and items and return the results in
item order; a progress bar counts finished items.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterable, Protocol


class Executor(Protocol):
    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], label: Callable[[Any], str] = str) -> list: ...


def default_jobs() -> int:
    """Worker processes: one per core this process may use."""
    return max(1, len(os.sched_getaffinity(0)))


def _bar(total: int, progress: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc="simulating", unit="run", disable=not progress, leave=False)


class LocalExecutor:
    """A process pool of `jobs` workers (1: run in this process, easiest to debug)."""

    def __init__(self, jobs: int | None = None, progress: bool = True):
        self.jobs = jobs or default_jobs()
        self.progress = progress

    def map(self, fn, items, label=str):
        items = list(items)
        out: dict[int, Any] = {}
        with _bar(len(items), self.progress) as bar:
            if self.jobs <= 1 or len(items) <= 1:
                for i, item in enumerate(items):
                    bar.set_postfix_str(label(item))
                    out[i] = fn(item)
                    bar.update()
            else:
                with ProcessPoolExecutor(max_workers=min(self.jobs, len(items))) as pool:
                    futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
                    for fut in as_completed(futures):
                        out[futures[fut]] = fut.result()
                        bar.set_postfix_str(label(items[futures[fut]]))
                        bar.update()
        return [out[i] for i in range(len(items))]


class DaskExecutor:
    """Items as tasks on a Dask distributed scheduler at `address` (e.g. tcp://host:8786)."""

    def __init__(self, address: str, progress: bool = True):
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'piezo-smc[cluster]'") from None
        try:
            self.client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        except ValueError as exc:
            raise ConnectionError(f"--scheduler {address!r} is not a scheduler address like "
                                  f"tcp://10.0.0.5:8786 ({exc})") from None
        self.progress = progress

    def map(self, fn, items, label=str):
        from distributed import as_completed as dask_completed
        items = list(items)
        futures = self.client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        out: dict[int, Any] = {}
        with _bar(len(items), self.progress) as bar:
            for fut in dask_completed(futures):
                out[index[fut.key]] = fut.result()
                bar.update()
        return [out[i] for i in range(len(items))]
