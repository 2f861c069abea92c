"""Independent work on a few threads (workbench/detection/parallel.py): results in the jobs'
order whatever the finishing order, the calling thread alone on one thread, glibc's malloc held
to one arena before a pool starts; the study's analyses kept together by key
(workbench/study/analysis_pool.py)."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from identification.compiled import evaluation_threads
from workbench.detection.parallel import ordered_map, tune_malloc
from workbench.study.analysis_pool import LONG_RECORD_SAMPLES, analysed_in_order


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
def test_malloc_is_held_to_one_arena_and_its_heap_on_glibc():
    assert tune_malloc() is True


def test_jobs_kept_together_run_in_turn_on_one_thread_and_come_in_order(tx40_model, monkeypatch):
    """Reference: the jobs' own order and a log of what ran where. Jobs with one key run one
    after another on one thread, in their order (the later find what the first evaluated), the
    results come in the jobs' order whatever the grouping, as they do without a key."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    ran = []

    def work(job):
        time.sleep(0.02 if job[1] == 0 else 0.0)  # the first group finishes last
        ran.append((job, threading.get_ident()))
        return job[0] * 10

    jobs = [(index, index % 3) for index in range(9)]  # keys 0, 1, 2, 0, 1, 2, …
    kept = list(analysed_in_order(tx40_model, work, jobs, samples=100, together=lambda j: j[1]))
    assert kept == [index * 10 for index in range(9)]
    assert list(analysed_in_order(tx40_model, work, jobs, samples=100)) == kept
    grouped = ran[: len(jobs)]
    for key in range(3):
        members = [(job, ident) for job, ident in grouped if job[1] == key]
        assert [job[0] for job, _ in members] == [key, key + 3, key + 6]  # in turn, in order
        assert len({ident for _, ident in members}) == 1  # on one thread
    assert len({ident for _, ident in grouped}) == 2


def test_an_error_in_a_group_stops_the_other_groups_between_their_jobs(tx40_model, monkeypatch):
    """Reference: a log of the jobs that ran. The first group's first job fails while the other
    group's first is under way; the error reaches the caller, and the other group makes no job
    after the one in hand (of its four)."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    ran = []

    def work(job):
        if job == (0, 0):
            time.sleep(0.02)  # the other group's first job under way
            raise ValueError("job 0")
        time.sleep(0.05)
        ran.append(job)
        return job

    jobs = [(index, index % 2) for index in range(8)]
    with pytest.raises(ValueError, match="job 0"):
        list(analysed_in_order(tx40_model, work, jobs, samples=100, together=lambda j: j[1]))
    assert 1 <= len([job for job in ran if job[1] == 1]) <= 2  # of the group's 4


def test_fewer_groups_than_threads_run_each_job_on_its_own(tx40_model, monkeypatch):
    """Reference: the threads that ran the jobs. One key on two threads would leave one idle:
    the jobs are then spread as without a key, their results still in order."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    callers = []

    def work(job):
        time.sleep(0.02)
        callers.append(threading.get_ident())
        return job

    jobs = list(range(6))
    results = list(analysed_in_order(tx40_model, work, jobs, samples=100, together=lambda j: 0))
    assert results == jobs
    assert len(set(callers)) == 2


def test_larger_groups_start_first_and_a_job_beside_others_evaluates_on_one_thread(
    tx40_model, monkeypatch
):
    """Reference: a log of the jobs as they start, and evaluation_threads() inside each. The
    group of three starts at once, before the single jobs listed ahead of it have finished
    (in the jobs' order it would wait for one of them); each job beside another sees one
    evaluation thread, a job on the only thread (a long record) the two that
    ``$IMPACT_WORKBENCH_THREADS`` allows."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    started = []

    def work(job):
        started.append(job)
        time.sleep(0.05 if job[1] in "ab" else 0.01)
        return evaluation_threads()

    jobs = [(0, "a"), (1, "b"), (2, "c"), (3, "c"), (4, "c")]
    results = list(analysed_in_order(tx40_model, work, jobs, samples=100, together=lambda j: j[1]))
    assert (2, "c") in started[:2]
    assert results == [1] * len(jobs)
    long = LONG_RECORD_SAMPLES + 1
    assert list(analysed_in_order(tx40_model, work, jobs, samples=long)) == [2] * len(jobs)


def test_groups_of_one_size_start_in_the_order_asked_for(tx40_model, monkeypatch):
    """Reference: a log of the groups as their first jobs start, one thread at a time taking
    the next. ``start`` puts the groups on record "b" before those on "a" (the jobs list "a"
    first); the results still come in the jobs' order."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    started = []

    def work(job):
        started.append(job[1:])
        time.sleep(0.02)
        return job[0]

    jobs = [(i, record, name) for i, (record, name) in enumerate(
        [("a", 1), ("a", 1), ("a", 2), ("a", 2), ("b", 1), ("b", 1), ("b", 2), ("b", 2)]
    )]  # fmt: skip
    results = list(
        analysed_in_order(
            tx40_model, work, jobs, samples=100, together=lambda job: job[1:],
            start=lambda key: (key[0] != "b", key[1]),
        )
    )  # fmt: skip
    assert results == list(range(len(jobs)))
    assert set(started[:2]) == {("b", 1), ("b", 2)}


def test_on_one_thread_the_groups_run_in_the_jobs_order(tx40_model, monkeypatch):
    """Reference: a log of the jobs as they run. On one thread (a long record) the groups keep
    the order of their first jobs, whatever their sizes, so that each result comes as soon as
    its job is done."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")
    ran = []
    jobs = [(0, "a"), (1, "b"), (2, "c"), (3, "c")]
    results = analysed_in_order(
        tx40_model, lambda job: ran.append(job) or job[0], jobs,
        samples=LONG_RECORD_SAMPLES + 1, together=lambda job: job[1],
    )  # fmt: skip
    assert list(results) == [0, 1, 2, 3]
    assert ran == jobs


def test_malloc_settings_the_environment_makes_are_left_as_they_are(monkeypatch):
    """Reference: glibc's names of its malloc variables and tunables. A setting made by
    ``MALLOC_*`` or ``GLIBC_TUNABLES`` counts as set (tune_malloc then leaves it); others not."""
    from workbench.detection.parallel import _set_in_environment

    for variable in ("MALLOC_ARENA_MAX", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.delenv("GLIBC_TUNABLES", raising=False)
    assert not any(map(_set_in_environment, ("arena_max", "mmap_threshold", "trim_threshold")))
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "1048576")
    monkeypatch.setenv("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=1:glibc.cpu.x86_shstk=0")
    assert _set_in_environment("mmap_threshold") and _set_in_environment("trim_threshold")
    assert not _set_in_environment("arena_max")
