"""``workbench bench campaign``: a 32-run campaign in-process and on a 2-worker Dask LocalCluster.

The campaign: tx40 rigid, T1 and T2, U1 and U2, D1, seeds 0–7, 4 s of co-simulation per run
with the Monte Carlo coverage rows (50 draws). Both sides are warmed first (model, compiled
evaluators and FMU loaded by one untimed run, in this process and on every worker), then timed
once each on empty output folders; the two tables are checked identical row for row. Reported:
both wall times, the speed-up (target ≥ 1.7× on 2 cores), the cluster's start and warm-up
times, and the Dask path's per-run overhead: (workers × Dask wall time − in-process time) / runs,
the worker-seconds each run costs beyond its in-process computation. Beside them, the speed-up
of the same number of processes on a pure-CPU loop: on a shared machine that is the ceiling.
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from workbench.campaign.execute import build_plant
from workbench.campaign.executors import (
    DaskExecutor,
    InProcessExecutor,
    attempt_run,
    attempt_shipped_run,
    ship_plants,
)
from workbench.campaign.run import run_campaign
from workbench.campaign.spec import campaign_from_mapping

CAMPAIGN = {
    "study": {
        "robot": "tx40",
        "duration": 4.0,
        "trajectories": ["T1", "T2"],
        "uncertainties": ["U1", "U2"],
        "differentiations": ["D1"],
        "monte_carlo_draws": 50,
    },
    "campaign": {"seeds": {"start": 0, "count": 8}, "coverage": True},
}
SPEEDUP_TARGET = 1.7


def _timed(work) -> tuple[float, object]:
    start = time.perf_counter()
    result = work()
    return time.perf_counter() - start, result


_BARRIER = None


def _join(barrier) -> None:
    global _BARRIER
    _BARRIER = barrier


def _meet(_) -> int:
    _BARRIER.wait(timeout=120)  # every worker is up before the timing starts
    return 0


def _burn(count: int) -> int:
    total = 0
    for i in range(count):
        total += i * i
    return total


def machine_parallel_speedup(workers: int, *, count: int = 5_000_000) -> float:
    """Speed-up of ``workers`` spawned processes on a pure-Python CPU loop over one process.

    It is what this machine offers now (other load on it lowers it): the campaign's ceiling.

    Parameters
    ----------
    workers : int
        Number of processes.
    count : int
        Iterations of the loop per process.

    Returns
    -------
    float
        Serial time of ``workers`` loops over their parallel time.
    """
    serial, _ = _timed(lambda: [_burn(count) for _ in range(workers)])
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(workers)
    with context.Pool(workers, initializer=_join, initargs=(barrier,)) as pool:
        pool.map(_meet, range(workers), chunksize=1)
        parallel, _ = _timed(lambda: pool.map(_burn, [count] * workers, chunksize=1))
    return serial / parallel


def _warm_up_run(campaign):
    """A run outside the timed campaign (another seed), to load what the first run loads."""
    return replace(campaign.runs[0], seed=campaign.runs[-1].seed + 1)


def benchmark_campaign(*, workers: int = 2, seeds: int = 8) -> dict:
    """Time the campaign in-process and on a ``workers``-process LocalCluster (module docstring).

    Parameters
    ----------
    workers : int
        LocalCluster workers (one thread each).
    seeds : int
        Seeds per [T, U] (8 → 32 runs).

    Returns
    -------
    dict
        Wall times (s), speed-up and its target, cluster start and warm-up (s), per-run
        overhead (ms), the machine's parallel speed-up, failures and whether the rows agree.
    """
    from dask.distributed import Client, LocalCluster

    data = {**CAMPAIGN, "campaign": {**CAMPAIGN["campaign"], "seeds": {"count": seeds}}}
    campaign = campaign_from_mapping(data, source="<bench campaign>")
    warm = _warm_up_run(campaign)
    plants = {warm.plant: build_plant(warm.plant)}
    attempt_run(warm, plants)
    with tempfile.TemporaryDirectory() as scratch:
        local_s, local = _timed(
            lambda: run_campaign(
                campaign, out=Path(scratch) / "local", executor=InProcessExecutor()
            )
        )
        start_s, cluster = _timed(
            lambda: LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
        )
        try:
            with Client(cluster) as client:
                shipped = ship_plants(plants, {warm.plant})
                warm_s, _ = _timed(lambda: client.run(attempt_shipped_run, warm, shipped))
                dask_s, distributed = _timed(
                    lambda: run_campaign(
                        campaign, out=Path(scratch) / "dask", executor=DaskExecutor(client=client)
                    )
                )
        finally:
            cluster.close()
    identical = local.summary.equals(distributed.summary) and local.coverage.equals(
        distributed.coverage
    )
    n_runs = len(campaign.runs)
    speedup = local_s / dask_s
    return {
        "runs": n_runs,
        "simulated_s_per_run": campaign.runs[0].settings.duration,
        "workers": workers,
        "cores": os.cpu_count(),
        "in_process_s": local_s,
        "dask_s": dask_s,
        "speedup": speedup,
        "cluster_start_s": start_s,
        "worker_warm_up_s": warm_s,
        "speedup_including_start": local_s / (dask_s + start_s + warm_s),
        "in_process_ms_per_run": 1e3 * local_s / n_runs,
        "dask_overhead_ms_per_run": 1e3 * (workers * dask_s - local_s) / n_runs,
        "machine_parallel_speedup": machine_parallel_speedup(workers),
        "failed_runs": len(local.failures) + len(distributed.failures),
        "identical_rows": bool(identical),
        "targets": {"speedup_at_least_1_7": speedup >= SPEEDUP_TARGET},
    }


def format_campaign_benchmark(result: dict) -> str:
    """A plain-text summary of :func:`benchmark_campaign`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_campaign` returns.

    Returns
    -------
    str
        The summary lines.
    """
    mark = {True: "met", False: "not met"}
    return "\n".join(
        [
            f"campaign of {result['runs']} runs ({result['simulated_s_per_run']:g} s simulated "
            f"each), {result['workers']} Dask workers on {result['cores']} cores",
            f"in-process         {result['in_process_s']:>8.2f} s "
            f"({result['in_process_ms_per_run']:.0f} ms/run)",
            f"Dask LocalCluster  {result['dask_s']:>8.2f} s "
            f"(start {result['cluster_start_s']:.2f} s, "
            f"warm-up {result['worker_warm_up_s']:.2f} s)",
            f"speed-up           {result['speedup']:>8.2f}x "
            f"({result['speedup_including_start']:.2f}x with start and warm-up)",
            f"Dask overhead      {result['dask_overhead_ms_per_run']:>8.1f} ms/run",
            f"machine            {result['machine_parallel_speedup']:>8.2f}x on a pure-CPU "
            f"{result['workers']}-process reference (the ceiling on this machine now)",
            f"rows identical: {result['identical_rows']}; failed runs: {result['failed_runs']}; "
            f"target >= {SPEEDUP_TARGET}x {mark[result['targets']['speedup_at_least_1_7']]}",
        ]
    )


__all__ = ["benchmark_campaign", "format_campaign_benchmark"]
