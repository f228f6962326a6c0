"""Exact-solver runs in parallel on all cores, with a progress bar on the terminal.

Each worker process opens one FMU instance of the extracted FMU and reuses it through
``fmi2Reset`` for every run it is given (instantiating costs more than a short run).
Runs go out in chunks, so that a worker is not sent thousands of tiny messages.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import TextIO

from .fmu import FmuHandle, HeldRun, Instance, hold_speed


@dataclass(frozen=True)
class HeldTask:
    """One exact-solver run: the vehicle, the speed to hold and the GPE."""

    params: Mapping[str, float]
    speed: float
    e: float


class _Worker:
    """The FMU instance of a worker process (one per process, made on first use)."""

    instance: Instance | None = None


def _init_worker(handle: FmuHandle) -> None:
    _Worker.instance = Instance(handle)


def _run_chunk(tasks: Sequence[HeldTask]) -> list[HeldRun]:
    inst = _Worker.instance
    assert inst is not None, "worker not initialized"
    return [hold_speed(inst, t.params, t.speed, t.e) for t in tasks]


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class ProgressBar:
    """A one-line bar on ``stream`` if it is a terminal; silent otherwise (logs, tests)."""

    WIDTH = 30

    def __init__(self, label: str, total: int, stream: TextIO | None = None):
        self.label, self.total, self.done = label, total, 0
        self.stream = sys.stderr if stream is None else stream
        self.shown = self.stream.isatty() and total > 0
        self.start = time.perf_counter()
        self._draw()

    def advance(self, n: int) -> None:
        """``n`` more runs finished."""
        self.done += n
        self._draw()

    def _draw(self) -> None:
        if not self.shown:
            return
        filled = int(self.WIDTH * self.done / self.total)
        bar = "#" * filled + "." * (self.WIDTH - filled)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r  {self.label}: [{bar}] {self.done}/{self.total} runs, {elapsed:.1f} s")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_held(handle: FmuHandle, tasks: Sequence[HeldTask], label: str,
             jobs: int | None = None) -> list[HeldRun]:
    """Every task on the exact solver, in parallel on ``jobs`` processes (default: all
    cores), results in task order. Raises :class:`wheelsetbogie.fmu.FmuRefused` if
    the FMU refuses a run."""
    jobs = available_cores() if jobs is None else max(1, jobs)
    bar = ProgressBar(label, len(tasks))
    if jobs == 1 or len(tasks) < 8:
        inst = Instance(handle)
        try:
            out = []
            for t in tasks:
                out.append(hold_speed(inst, t.params, t.speed, t.e))
                bar.advance(1)
            return out
        finally:
            inst.close()
    # About four chunks per worker: large enough to amortize the messages, small
    # enough to balance runs of different lengths.
    size = max(1, len(tasks) // (4 * jobs))
    chunks = [(i, tasks[i:i + size]) for i in range(0, len(tasks), size)]
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    results: dict[int, list[HeldRun]] = {}
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_init_worker,
                             initargs=(handle,)) as pool:
        futures = {pool.submit(_run_chunk, chunk): start for start, chunk in chunks}
        for future in as_completed(futures):
            runs = future.result()
            results[futures[future]] = runs
            bar.advance(len(runs))
    return [run for start, _ in chunks for run in results[start]]
