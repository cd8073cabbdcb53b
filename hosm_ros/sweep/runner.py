"""The runs of a sweep in chunks: in this process, in local worker processes, or on Dask.

A :class:`Chunk` is a few runs (their indices and overrides) and what it takes to run them
anywhere: the scenario's name (or path) and the fixed overrides, no arrays. :func:`run_chunk`
runs them (one batch, :func:`hosm_ros.offline.simulate_batch`, where the driver has it and
the scenario runs batched; else one :func:`~hosm_ros.offline.simulate` per run) and returns
only their rows of figures (:mod:`~hosm_ros.sweep.figures_of_merit`), never trajectories. The
local pool and a Dask cluster call the same function on the same chunks, so their tables are
equal bit for bit; the rows are put in run order whatever order the chunks end in.

Choices: ``chunk`` (runs per chunk) defaults to :data:`CHUNK` whatever the number of workers,
so that a table does not depend on where it was computed (a batch's arithmetic is elementwise,
but its width is the chunk's); ``workers`` defaults to the machine's cores. Dask is imported
only when a scheduler is given (``hosm --version`` stays fast).
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hosm_ros import offline
from hosm_ros.sweep import figures_of_merit, spec

#: Runs per chunk by default (a choice: a batch step costs about the same from 64 to 500 runs,
#: numpy's fixed cost per operation, so a motor_position run-step at 10 kHz costs 4.2 us in a
#: batch of 64, 0.94 us in one of 250 and 0.53 us in one of 500, measured here in one command;
#: 500 makes 1000 runs one chunk per core of a 2-core machine, and a chunk's kept signals at
#: 50,000 steps about 0.8 GB: the tracked output, the input, s and the reference).
CHUNK = 500
#: Runs per chunk at most when each run is simulated alone (a supervised scenario): one, so that
#: every worker has runs to do and the progress bar moves with each (a run takes about a second,
#: next to which sending it costs nothing; the table does not depend on the chunking).
SINGLE_CHUNK = 1
#: The signals the figures of merit read (and the states, for a model's stopping distance).
SIGNALS = ('y', 'u', 's', 'reference')

Row = dict[str, Any]


@dataclass(frozen=True)
class Chunk:
    """Runs to do together: ``runs`` as (index, overrides), of ``scenario`` in ``params``."""

    scenario: str
    params: str | None
    fixed: spec.Overrides
    runs: tuple[tuple[int, spec.Overrides], ...]
    band: float = 0.02
    hf_cutoff: float = 50.0
    batched: bool = True   # one simulate_batch where the driver has it (False: one simulate per run)

    def transfer(self, rows: Sequence[Row] | None = None) -> tuple[int, int]:
        """Bytes of this chunk pickled (what a worker is sent) and of its ``rows`` (what it returns)."""
        return len(pickle.dumps(self)), len(pickle.dumps(list(rows or [])))


def _simulated(chunk: Chunk, signals: tuple[str, ...], outputs: tuple[str, ...],
               states: tuple[str, ...]) -> Iterator[tuple[int, spec.Overrides, Any]]:
    """Each run of ``chunk`` as (index, overrides, OfflineRun), a batch keeping ``signals`` and
    of ``y`` and ``x`` the rows of ``outputs`` and ``states``."""
    params = None if chunk.params is None else Path(chunk.params)
    overrides = [ov for _, ov in chunk.runs]
    if chunk.batched:
        batch = offline.simulate_batch(chunk.scenario, overrides, params=params, signals=signals, outputs=outputs,
                                       states=states)
        for i, (index, ov) in enumerate(chunk.runs):
            yield index, ov, batch.run(i)
        return
    for index, ov in chunk.runs:
        yield index, ov, offline.simulate(chunk.scenario, params=params, overrides=ov)


def run_chunk(chunk: Chunk) -> list[Row]:
    """The rows of ``chunk``'s runs: ``run``, the figures, ``set`` (see the module docstring)."""
    params = None if chunk.params is None else Path(chunk.params)
    base = spec.Baseline(offline.load(chunk.scenario, params, chunk.fixed))
    rows = []
    distance = figures_of_merit.DISTANCE_STATE in base.state_names
    signals = SIGNALS + (('x',) if distance else ())
    # the figures read the tracked outputs and the distance state: only those rows are kept (a
    # 500-run chunk of 50,000 steps keeps 200 MB of y for one tracked output, not 800 MB for four)
    states = (figures_of_merit.DISTANCE_STATE,) if distance else ()
    for index, ov, run in _simulated(chunk, signals, base.tracked, states):
        end_steps = round(base.run_duration(ov) / base.dt)
        figures = figures_of_merit.run_figures(run, base.tracked, base.dt, base.input_limits(ov), base.state_names,
                                               end_steps, chunk.band, chunk.hf_cutoff)
        rows.append({'run': index, **figures, 'set': spec.set_arguments(ov)})
    return rows


def chunks(plan: spec.Plan, scenario: str, params: str | None, size: int = CHUNK, band: float = 0.02,
           hf_cutoff: float = 50.0, batched: bool = True) -> list[Chunk]:
    """``plan``'s runs cut into chunks of ``size`` runs, in run order within each group of runs
    that share the values shaping a batch (:meth:`~hosm_ros.sweep.spec.Plan.shape_of`: ``dt``,
    an integrator, a choice, ...; one group when nothing of the kind varies). A chunk's fixed
    overrides carry its group's values, so that its runs are built as one batch. Runs simulated
    one by one (a supervised scenario) go :data:`SINGLE_CHUNK` at most to a chunk."""
    batched = batched and plan.batched
    if not batched:
        size = min(size, SINGLE_CHUNK)
    groups: dict[tuple, list[spec.RunSpec]] = {}
    for r in plan.runs:
        groups.setdefault(plan.shape_of(r), []).append(r)
    out = []
    for group in groups.values():
        fixed = {node: dict(v) for node, v in plan.fixed.items()}
        for node, values in plan.shaping_overrides(group[0]).items():
            fixed.setdefault(node, {}).update(values)
        runs = [(r.index, r.overrides) for r in group]
        out += [Chunk(scenario, params, fixed, tuple(runs[i:i + size]), band, hf_cutoff, batched)
                for i in range(0, len(runs), size)]
    return out


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count() or 1)


Progress = Callable[[int, int], None]


def _gather(results: Iterator[list[Row]], total: int, progress: Progress | None) -> list[Row]:
    rows: list[Row] = []
    for part in results:
        rows += part
        if progress is not None:
            progress(len(rows), total)
    return sorted(rows, key=lambda row: row['run'])


def run_local(work: Sequence[Chunk], workers: int | None = None, progress: Progress | None = None) -> list[Row]:
    """Every chunk in ``workers`` local processes (1: in this process), rows in run order."""
    total = sum(len(c.runs) for c in work)
    workers = min(workers or default_workers(), len(work)) or 1
    if workers == 1:
        return _gather((run_chunk(c) for c in work), total, progress)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_chunk, c) for c in work]
        try:
            return _gather((f.result() for f in as_completed(futures)), total, progress)
        except BaseException:
            for f in futures:
                f.cancel()
            raise


@dataclass
class Transfer:
    """What the chunks cost in transfer to and from a Dask cluster (pickled bytes)."""

    chunks: int = 0
    sent: int = 0
    returned: int = 0

    def describe(self) -> str:
        if not self.chunks:
            return 'no chunk sent'
        return (f'{self.chunks} chunks, {self.sent / self.chunks / 1024:.1f} KiB sent and '
                f'{self.returned / self.chunks / 1024:.1f} KiB returned per chunk')


def run_dask(work: Sequence[Chunk], scheduler: Any, progress: Progress | None = None,
             transfer: Transfer | None = None) -> list[Row]:
    """Every chunk on the Dask cluster at ``scheduler`` (an address such as
    ``tcp://HOST:8786``, or a :class:`distributed.Client`), rows in run order.

    The workers need hosm_ros installed (the same version) and the scenario: a suite
    scenario by name, or a scenario file at the same path on every worker."""
    from distributed import Client, as_completed as dask_completed
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler, timeout=30)
    try:
        futures = client.map(run_chunk, list(work), pure=False)
        total = sum(len(c.runs) for c in work)
        chunk_of = {f.key: c for f, c in zip(futures, work)}

        def results() -> Iterator[list[Row]]:
            for future in dask_completed(futures):
                rows = future.result()
                if transfer is not None:
                    sent, returned = chunk_of[future.key].transfer(rows)
                    transfer.chunks += 1
                    transfer.sent += sent
                    transfer.returned += returned
                yield rows
        return _gather(results(), total, progress)
    finally:
        if client is not scheduler:
            client.close()


def run(plan: spec.Plan, scenario: str, params: str | None = None, chunk: int = CHUNK,
        workers: int | None = None, scheduler: Any = None, progress: Progress | None = None,
        transfer: Transfer | None = None, band: float = 0.02, hf_cutoff: float = 50.0) -> list[Row]:
    """Every run of ``plan``: on the Dask cluster at ``scheduler`` when given, else locally."""
    work = chunks(plan, scenario, params, max(1, chunk), band, hf_cutoff)
    if scheduler is not None:
        return run_dask(work, scheduler, progress, transfer)
    return run_local(work, workers, progress)

