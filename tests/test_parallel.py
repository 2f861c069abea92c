"""Independent work on a few threads (workbench/detection/parallel.py): results in the jobs'
order whatever the finishing order, the calling thread alone on one thread, glibc's malloc held
to one arena before a pool starts."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from workbench.detection.parallel import one_malloc_arena, ordered_map


def _slow_first(job: int) -> tuple[int, int]:
    time.sleep(0.05 if job == 0 else 0.0)  # the first job finishes last
    return job * job, threading.get_ident()


@pytest.mark.parametrize("threads", [1, 3])
def test_results_come_in_the_jobs_order(threads):
    results = list(ordered_map(_slow_first, range(7), threads))
    assert [value for value, _ in results] == [j * j for j in range(7)]
    callers = {ident for _, ident in results}
    if threads == 1:
        assert callers == {threading.get_ident()}  # no pool thread, no arena of its own
    else:
        assert threading.get_ident() not in callers


def test_an_error_in_a_job_reaches_the_caller():
    def work(job):
        if job == 2:
            raise ValueError("job 2")
        return job

    with pytest.raises(ValueError, match="job 2"):
        list(ordered_map(work, range(4), 2))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_malloc_is_held_to_one_arena_on_glibc():
    assert one_malloc_arena() is True
