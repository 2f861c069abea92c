"""The fault catalogue of ``workbench campaign``: bad campaign files and options, bad output
folders, corrupt run files, failing runs, killed and interrupted campaigns.

Bad input: exit status 2, one ``workbench campaign: error:`` line without a traceback naming
the key (or option, or folder), and nothing written. Faults met while running: the output
folder is either complete (its tables equal those of the same campaign run uninterrupted, read
back from CSV; tolerance: none, the run files keep floats bit for bit) or marked by its
``campaign.json`` (state ``running``, ``failed`` with the failed runs, ``interrupted``).
Killed campaigns are real processes (``python -m workbench campaign``) killed with SIGKILL; no
process they started may survive them.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import interruptible, read_only_folder
from workbench.campaign import campaign_from_mapping, run_campaign
from workbench.campaign.store import MANIFEST
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
STUDY = """[study]
duration = 1.0
trajectories = ["T1"]
differentiations = ["D1"]
"""
TWO_RUNS = STUDY + '[campaign]\nuncertainties = ["U1"]\nseeds = [0, 1]\n'
FOUR_RUNS = STUDY + '[campaign]\nuncertainties = ["U1", "U2"]\nseeds = [0, 1]\n'
OTHER = STUDY + '[campaign]\nuncertainties = ["U2"]\nseeds = [5]\n'


def parsed(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The two campaigns run uninterrupted, in-process: their folders."""
    folders = {}
    for name, text in (("two", TWO_RUNS), ("four", FOUR_RUNS)):
        out = tmp_path_factory.mktemp(f"reference-{name}")
        run_campaign(campaign_from_mapping(parsed(text), source=f"{name}.toml"), out=out)
        folders[name] = out
    return folders


def write_config(folder: Path, text: str, name: str = "campaign.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def one_error_line(captured, *words: str) -> str:
    assert "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("workbench campaign: error: "), lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def manifest(out: Path) -> dict:
    return json.loads((out / MANIFEST).read_text())


def assert_same_tables(out: Path, reference: Path) -> None:
    """Complete and consistent: the summary equals the uninterrupted campaign's, the manifest
    says complete and every run file is one of its runs."""
    pd.testing.assert_frame_equal(
        pd.read_csv(out / "summary.csv"), pd.read_csv(reference / "summary.csv"), check_exact=True
    )
    assert manifest(out)["state"] == "complete"
    assert manifest(out)["keys"] == manifest(reference)["keys"]
    assert sorted(p.name for p in (out / "runs").glob("*.json")) == sorted(
        p.name for p in (reference / "runs").glob("*.json")
    )


BAD_FILES = {
    # name: (campaign file, words of the message)
    "negative seed": (STUDY + "[campaign]\nseeds = [0, -1]\n", ["campaign.seeds[1] = -1"]),
    "negative seed range": (
        STUDY + "[campaign]\nseeds = {start = -3, count = 2}\n",
        ["campaign.seeds.start = -3 must be ≥ 0"],
    ),
    "negative study seed": (
        STUDY + "seed = -1\n[campaign]\nuncertainties = ['U1']\n",
        ["study.seed = -1 must be ≥ 0"],
    ),
    "text seed": (STUDY + "[campaign]\nseeds = ['one']\n", ["campaign.seeds[0] = 'one'"]),
    "empty robots": (STUDY + "[campaign]\nrobots = []\n", ["campaign.robots = [] (and no"]),
    "empty trajectories": (STUDY + "[campaign]\ntrajectories = []\n", ["campaign.trajectories"]),
    "empty uncertainties": (
        STUDY + "[campaign]\nuncertainties = []\n",
        ["campaign.uncertainties = [] (and no campaign.percents) crosses into no runs"],
    ),
    "empty differentiations": (
        STUDY + "[campaign]\ndifferentiations = []\n",
        ["campaign.differentiations = []"],
    ),
    "empty kappa": (STUDY + "[campaign]\nkappa = []\n", ["campaign.kappa = []"]),
    "empty k": (STUDY + "[campaign]\nk = []\n", ["campaign.k = []"]),
    "empty seeds": (STUDY + "[campaign]\nseeds = []\n", ["campaign.seeds = []"]),
    "negative kappa": (STUDY + "[campaign]\nkappa = [-1e-6]\n", ["campaign.kappa[0] = -1e-06"]),
    "negative workers": (STUDY + "[campaign]\nworkers = -1\n", ["campaign.workers = -1"]),
    "zero connect timeout": (
        STUDY + "[campaign]\nconnect_timeout = 0\n",
        ["campaign.connect_timeout = 0 must be > 0"],
    ),
    "unknown key": (STUDY + "[campaign]\nseed = [1]\n", ["unknown key campaign.seed"]),
    "not TOML": ("[study\nduration = 1\n", ["campaign.toml"]),
}


@pytest.mark.parametrize("case", list(BAD_FILES), ids=list(BAD_FILES))
def test_a_bad_campaign_file_is_refused_naming_the_key(case, tmp_path, capsys):
    text, words = BAD_FILES[case]
    config = write_config(tmp_path, text)
    out = tmp_path / "out"
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 2
    one_error_line(capsys.readouterr(), "campaign.toml", *words)
    assert not out.exists()


@pytest.mark.parametrize(
    ("workers", "words"),
    [("0", ["--workers 0: must be ≥ 1"]), ("-2", ["--workers -2: must be ≥ 1"])],
    ids=["zero workers", "negative workers"],
)
def test_workers_below_one_are_refused(workers, words, tmp_path, capsys):
    config = write_config(tmp_path, TWO_RUNS)
    out = tmp_path / "out"
    arguments = ["campaign", str(config), "--out", str(out), "--quiet", "--workers", workers]
    assert main([*arguments, "--executor", "processes"]) == 2
    one_error_line(capsys.readouterr(), *words)
    assert not out.exists()


def test_out_an_existing_file_is_refused(tmp_path, capsys):
    config = write_config(tmp_path, TWO_RUNS)
    out = tmp_path / "taken"
    out.write_text("mine")
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 2
    one_error_line(capsys.readouterr(), f"--out {out}: is a file, not a folder")
    assert out.read_text() == "mine"


def test_out_a_read_only_folder_is_refused(tmp_path, capsys):
    config = write_config(tmp_path, TWO_RUNS)
    with read_only_folder(tmp_path / "read-only") as out:
        assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 2
        one_error_line(capsys.readouterr(), f"--out {out}: cannot write there")
        assert list(out.iterdir()) == []


def test_an_unreachable_scheduler_is_named_within_the_timeout(tmp_path, capsys):
    """Nothing listens on port 1: the error names the address within the 1 s timeout (the
    bound of the test: 30 s, for the plant FMU built first)."""
    text = TWO_RUNS + 'executor = "dask"\nscheduler = "tcp://127.0.0.1:1"\nconnect_timeout = 1\n'
    config = write_config(tmp_path, text)
    out = tmp_path / "out"
    started = time.perf_counter()
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 2
    assert time.perf_counter() - started < 30.0
    one_error_line(
        capsys.readouterr(), "cannot reach the Dask scheduler at 'tcp://127.0.0.1:1' within 1 s"
    )
    state = manifest(out)
    assert state["state"] == "interrupted" and "Dask scheduler" in state["error"]


def test_another_campaigns_folder_is_refused_unless_resumed(reference, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference["two"], out)
    before = sorted(p.name for p in out.rglob("*"))
    config = write_config(tmp_path, OTHER, "other.toml")
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 2
    one_error_line(
        capsys.readouterr(),
        f"--out {out} holds another campaign's runs",
        "from two.toml; 2 of its 2 runs are not runs of",
        "--resume",
    )
    assert sorted(p.name for p in out.rglob("*")) == before  # left as it was
    assert main(["campaign", str(config), "--out", str(out), "--quiet", "--resume"]) == 0
    assert manifest(out)["source"] == str(config) and len(manifest(out)["keys"]) == 1
    assert (
        len(pd.read_csv(out / "summary.csv"))
        == len(pd.read_csv(reference["two"] / "summary.csv")) // 2
    )


def truncated(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:100])


def emptied(path: Path) -> None:
    path.write_bytes(b"")


def not_utf8(path: Path) -> None:
    path.write_bytes(b"\xff\xfe\x00garbage")


def a_list(path: Path) -> None:
    path.write_text("[1, 2, 3]")


def other_key(path: Path) -> None:
    document = json.loads(path.read_text())
    path.write_text(json.dumps({**document, "key": "another-run"}))


def no_summary(path: Path) -> None:
    document = json.loads(path.read_text())
    del document["summary"]
    path.write_text(json.dumps(document))


CORRUPTIONS = {
    "truncated": (truncated, "not JSON"),
    "empty": (emptied, "not JSON"),
    "not UTF-8": (not_utf8, "not JSON"),
    "a list": (a_list, "not a JSON object"),
    "another key": (other_key, "its key 'another-run' is not its file name's"),
    "no summary": (no_summary, "its field 'summary' is missing"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS), ids=list(CORRUPTIONS))
def test_a_corrupt_run_file_is_named_set_aside_and_recomputed(case, reference, tmp_path, capsys):
    corrupt, reason = CORRUPTIONS[case]
    out = tmp_path / "out"
    shutil.copytree(reference["two"], out)
    victim = sorted((out / "runs").glob("*.json"))[1]
    corrupt(victim)
    config = write_config(tmp_path, TWO_RUNS, "two.toml")
    assert main(["campaign", str(config), "--out", str(out), "--quiet", "--dry-run"]) == 0
    assert "corrupt: to be set aside" in capsys.readouterr().out
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    assert f"set aside corrupt run file {victim}.corrupt ({reason}" in captured.out
    assert "1 runs computed, 1 already done" in captured.out
    assert (victim.parent / f"{victim.name}.corrupt").exists()
    pd.testing.assert_frame_equal(
        pd.read_csv(out / "summary.csv"),
        pd.read_csv(reference["two"] / "summary.csv"),
        check_exact=True,
    )
    assert manifest(out)["state"] == "complete"


def test_leftover_temporary_files_of_a_killed_writer_are_removed(reference, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference["two"], out)
    leftover = out / "runs" / ".some-run.json.x1y2z3"
    leftover.write_text('{"key": "some-ru')
    config = write_config(tmp_path, TWO_RUNS, "two.toml")
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    assert not leftover.exists()
    assert_same_tables(out, reference["two"])


def test_a_failing_run_is_named_the_others_kept_and_the_folder_marked_failed(tmp_path, capsys):
    """One run needs an estimate file that is not there: exit 1, the run named, the other
    run's file kept, the manifest ``failed`` with the failed key; once the file exists the
    resumed campaign computes only the failed run."""
    missing = tmp_path / "estimate.json"
    text = STUDY.replace("[study]\n", f"[study]\nestimate = '{missing}'\n")
    text += '[campaign]\nuncertainties = ["U1", "estimate"]\n'
    config = write_config(tmp_path, text)
    out = tmp_path / "out"
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    failed = re.findall(r"^failed: (\S+): ", captured.out, flags=re.MULTILINE)
    assert len(failed) == 1 and "_estimate_" in failed[0]
    assert "estimate.json" in captured.out
    state = manifest(out)
    assert state["state"] == "failed" and state["failed"] == failed
    assert [p.stem for p in (out / "runs").glob("*.json")] == [
        key for key in state["keys"] if key not in failed
    ]
    assert list(pd.read_csv(out / "failures.csv")["run"]) == failed


def test_the_manifest_says_running_until_the_campaign_ends(tmp_path):
    """Seen from the progress callback, after the first run: ``running``; at the end
    ``complete``."""
    campaign = campaign_from_mapping(parsed(TWO_RUNS), source="two.toml")
    states = []

    def progress(state):
        if state.done == 1:
            states.append(manifest(tmp_path)["state"])

    run_campaign(campaign, out=tmp_path, progress=progress)
    assert states == ["running"] and manifest(tmp_path)["state"] == "complete"


# Real processes, killed.


def processes() -> dict[int, tuple[int, str]]:
    """pid → (parent pid, state letter) of every live process, from /proc."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
        except OSError:
            continue
        parent = int(re.search(r"^PPid:\s+(\d+)", status, flags=re.MULTILINE).group(1))
        state = re.search(r"^State:\s+(\S)", status, flags=re.MULTILINE).group(1)
        table[int(entry.name)] = (parent, state)
    return table


def descendants(pid: int) -> set[int]:
    table = processes()
    found, stack = set(), [pid]
    while stack:
        parent = stack.pop()
        children = [child for child, (ppid, _) in table.items() if ppid == parent]
        found.update(children)
        stack.extend(children)
    return found


def alive(pids: set[int]) -> set[int]:
    """The pids still running (zombies waiting for init to reap them count as dead)."""
    table = processes()
    return {pid for pid in pids if pid in table and table[pid][1] != "Z"}


def holding(out: Path) -> set[int]:
    """Live processes whose command line names the folder ``out``."""
    found = set()
    for pid in alive(set(processes())):
        try:
            if str(out).encode() in Path(f"/proc/{pid}/cmdline").read_bytes():
                found.add(pid)
        except OSError:
            continue
    return found


def start_campaign(config: Path, out: Path, *extra: str) -> subprocess.Popen:
    """The campaign in the background; its temporary folder is one beside ``out``, where a
    killed campaign's processes leave their plant FMUs' files."""
    scratch = out.parent / "scratch"
    scratch.mkdir(exist_ok=True)
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(scratch)}
    return subprocess.Popen(
        [sys.executable, "-m", "workbench", "campaign", str(config), "--out", str(out), "--quiet",
         *extra],
        env=environment,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=interruptible,
    )  # fmt: skip


def wait_for_run_files(out: Path, count: int, process: subprocess.Popen, timeout: float = 180):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list((out / "runs").glob("*.json"))) >= count:
            return
        if process.poll() is not None:
            pytest.fail(f"the campaign ended early: {process.communicate()}")
        time.sleep(0.05)
    process.kill()
    pytest.fail(f"no {count} run files in {timeout} s")


def stopped(process: subprocess.Popen) -> None:
    """Reap a killed process and close its pipes (which surviving children would hold open)."""
    process.wait(timeout=10)
    process.stdout.close()
    process.stderr.close()


def wait_until_gone(pids: set[int], timeout: float = 10.0) -> set[int]:
    deadline = time.monotonic() + timeout
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return alive(pids)


def end(pids: set[int]) -> None:
    """SIGKILL the processes of a failed test, so that they do not outlive it."""
    for pid in pids:
        os.kill(pid, signal.SIGKILL)


def resume_in_process(config: Path, out: Path, capsys) -> None:
    assert main(["campaign", str(config), "--out", str(out), "--quiet"]) == 0
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_a_killed_process_campaign_leaves_no_worker_and_resumes_to_the_same_tables(
    reference, tmp_path, capsys, executor
):
    """SIGKILL on a campaign whose runs are in worker processes: its own pool's, or a Dask
    LocalCluster's (whose worker processes watch a pipe from their parent and exit when it
    closes); no worker outlives it, and the resumed campaign gives the uninterrupted tables."""
    config = write_config(tmp_path, FOUR_RUNS, "four.toml")
    out = tmp_path / "out"
    campaign = start_campaign(config, out, "--executor", executor, "--workers", "2")
    wait_for_run_files(out, 1, campaign)
    workers = descendants(campaign.pid)
    assert len(workers) >= 2  # the two workers (and multiprocessing's resource tracker)
    campaign.send_signal(signal.SIGKILL)
    stopped(campaign)
    survivors = wait_until_gone(workers)
    end(survivors)
    assert survivors == set(), "workers outlived their campaign"
    assert holding(out) == set()
    assert manifest(out)["state"] == "running"  # not complete: marked by its manifest
    assert len(list((out / "runs").glob("*.json"))) < 4
    resume_in_process(config, out, capsys)
    assert_same_tables(out, reference["four"])


@pytest.mark.slow
def test_a_killed_worker_fails_its_runs_keeps_the_others_and_resumes(reference, tmp_path, capsys):
    """SIGKILL on one worker breaks the pool: the campaign ends with exit 1, names the runs
    it could not finish, keeps the finished ones; the resumed campaign completes."""
    config = write_config(tmp_path, FOUR_RUNS, "four.toml")
    out = tmp_path / "out"
    campaign = start_campaign(config, out, "--executor", "processes", "--workers", "2")
    wait_for_run_files(out, 1, campaign)
    started = descendants(campaign.pid)
    workers = [pid for pid in started if b"resource_tracker" not in _cmdline(pid)]
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = campaign.communicate(timeout=120)
    assert campaign.returncode == 1, stderr
    assert "Traceback" not in stderr
    failed = re.findall(r"^failed: (\S+): (\w+)", stdout, flags=re.MULTILINE)
    assert failed and {error for _, error in failed} == {"BrokenProcessPool"}
    state = manifest(out)
    assert state["state"] == "failed" and state["failed"] == sorted(key for key, _ in failed)
    finished = {p.stem for p in (out / "runs").glob("*.json")}
    assert finished and finished.isdisjoint(state["failed"])
    survivors = wait_until_gone(started)
    end(survivors)
    assert survivors == set()
    resume_in_process(config, out, capsys)
    assert_same_tables(out, reference["four"])


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


@pytest.mark.slow
def test_a_killed_in_process_campaign_resumes_to_the_same_tables(reference, tmp_path, capsys):
    config = write_config(tmp_path, FOUR_RUNS, "four.toml")
    out = tmp_path / "out"
    campaign = start_campaign(config, out)
    wait_for_run_files(out, 1, campaign)
    campaign.send_signal(signal.SIGKILL)
    stopped(campaign)
    assert manifest(out)["state"] == "running"
    resume_in_process(config, out, capsys)
    assert_same_tables(out, reference["four"])


INTERRUPTS = {
    "ctrl-c": (signal.SIGINT, 130, "interrupted", "KeyboardInterrupt"),
    "sigterm": (signal.SIGTERM, 143, "terminated (SIGTERM)", "Terminated"),
}


@pytest.mark.slow
@pytest.mark.parametrize("interrupt", INTERRUPTS)
def test_an_interrupt_keeps_the_finished_runs_marks_the_folder_and_resumes(
    reference, tmp_path, capsys, interrupt
):
    """Ctrl-C or SIGTERM: the command says once what it kept (not again as the command line's
    own interruption line), exits 130 or 143, and the resumed campaign completes."""
    number, status, what, error = INTERRUPTS[interrupt]
    config = write_config(tmp_path, FOUR_RUNS, "four.toml")
    out = tmp_path / "out"
    campaign = start_campaign(config, out)
    wait_for_run_files(out, 1, campaign)
    campaign.send_signal(number)
    _, stderr = campaign.communicate(timeout=60)
    assert campaign.returncode == status, stderr
    assert "Traceback" not in stderr
    assert f"{what}: the finished runs are kept" in stderr
    assert stderr.count(what) == 1, stderr
    state = manifest(out)
    assert state["state"] == "interrupted" and state["error"].startswith(error)
    kept = len(list((out / "runs").glob("*.json")))
    assert 1 <= kept < 4
    assert len(pd.read_csv(out / "summary.csv")) == kept * 6  # the finished runs' rows
    resume_in_process(config, out, capsys)
    assert_same_tables(out, reference["four"])
