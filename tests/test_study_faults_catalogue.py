"""Catalogue of bad inputs to the study, the main job and the reports, and of interrupted runs.

Each case goes through the command line as a user types it (``workbench.cli.main``), and asserts
the exit status 2 (the CLI's status for a :class:`WorkbenchError`: any other exception would
escape ``main`` with a traceback and fail the test), the file and key named in the one-line
message, and that no output folder was left. The interruption cases kill real processes and
check that the output folder is either absent, the previous complete one, or ``OUT.failed/``
with a manifest of status ``"failed"``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from identification import DynamicModel, load_robot
from identification.catalog import catalog_path
from identification.estimate import Estimate
from reports.folders import MANIFEST
from tests.helpers import interruptible
from workbench.cli import main

REPOSITORY = Path(__file__).resolve().parents[1]

SHORT_COLLISION = "[study.collision]\nfirst = 0.3\nspacing = 0.25\nduration = 0.05\n"
"""Six collisions that end at 1.6 s, inside a 2 s run."""

SHORT_STUDY = (
    "[study]\nduration = 2.0\ntrajectories = ['T1']\nuncertainties = ['U1']\n"
    "differentiations = ['D1']\nmonte_carlo_draws = 10\nobserver_gains = []\n" + SHORT_COLLISION
)
"""A study that co-simulates and analyses in a few seconds."""


def refused(capsys, args: list[str], *named: str) -> str:
    """Run the CLI; assert exit status 2, one error line naming ``named``; return the line."""
    status = main(args)
    err = capsys.readouterr().err
    assert status == 2, err
    lines = [line for line in err.splitlines() if line.startswith("workbench ")]
    assert len(lines) == 1, err
    for name in named:
        assert name in lines[0], f"{name!r} not named in: {lines[0]}"
    return lines[0]


# --- [study] keys -------------------------------------------------------------------------

STUDY_KEYS = [
    ("empty trajectories", "trajectories = []", "study.trajectories"),
    ("empty uncertainties", "uncertainties = []", "study.uncertainties"),
    ("empty differentiations", "differentiations = []", "study.differentiations"),
    ("empty formulations", "model = 'elastic'\nformulations = []", "study.formulations"),
    ("repeated trajectory", "trajectories = ['T1', 'T1']", "study.trajectories"),
    ("repeated uncertainty", "uncertainties = ['U1', 'U1']", "study.uncertainties"),
    ("repeated filter", "differentiations = ['D1', 'D1']", "study.differentiations"),
    ("repeated gain", "observer_gains = [10.0, 10.0]", "study.observer_gains"),
    ("repeated kappa", "observer_kappas = [1e-5, 1e-5]", "study.observer_kappas"),
    ("unknown trajectory", "trajectories = ['T9']", "T9"),
    ("unknown uncertainty", "uncertainties = ['U7']", "U7"),
    ("unknown filter", "differentiations = ['D9']", "D9"),
    ("unknown formulation", "model = 'elastic'\nformulations = ['fl3']", "fl3"),
    ("trajectories not a list", "trajectories = 'T1'", "study.trajectories"),
    ("negative seed", "seed = -1", "study.seed"),
    ("fractional seed", "seed = 1.5", "study.seed"),
    ("text seed", "seed = 'one'", "study.seed"),
    ("boolean seed", "seed = true", "study.seed"),
    ("zero kappa", "kappa = 0.0", "study.kappa"),
    ("negative kappa", "kappa = -1e-6", "study.kappa"),
    ("zero ts", "ts = 0.0", "study.ts"),
    ("ts below a microsecond", "ts = 1e-7", "study.ts"),
    ("zero duration", "duration = 0.0", "study.duration"),
    ("negative duration", "duration = -1.0", "study.duration"),
    ("nan duration", "duration = nan", "study.duration"),
    ("infinite k", "k = inf", "study.k"),
    ("negative k", "k = -1.0", "study.k"),
    ("zero k", "k = 0.0", "study.k"),
    ("map without an FMU", "map = 'their.toml'", "study.map"),
    ("settle time the whole run", "settle_time = 10.0", "study.settle_time"),
    ("settle time leaving 5 samples", "settle_time = 9.995", "study.settle_time"),
    ("negative settle time", "settle_time = -0.1", "study.settle_time"),
    ("no Monte Carlo draw", "monte_carlo_draws = 0", "study.monte_carlo_draws"),
    ("unknown model", "model = 'flexible'", "study.model"),
    ("unknown bounds source", "bounds_from = 'guess'", "study.bounds_from"),
    ("unknown observer form", "observer_form = 'rk4'", "study.observer_form"),
    ("negative observer gain", "observer_gains = [-1.0]", "study.observer_gains"),
    ("unstable Euler gain", "observer_form = 'euler'\nobserver_gains = [5000.0]", "observer_gains"),
    ("zero sweep kappa", "observer_kappas = [0.0]", "study.observer_kappas"),
    ("negative Kalman intensity", "kalman_intensities = [-1.0]", "study.kalman_intensities"),
    ("repeated Kalman intensity", "kalman_intensities = [1.0, 1.0]", "study.kalman_intensities"),
    ("unknown Kalman model", "kalman_model = 'wiener'", "study.kalman_model"),
    ("unknown Kalman gain", "kalman_gain = 'fixed'", "study.kalman_gain"),
    ("negative sweep speed", "observer_speeds = [-1.0]", "study.observer_speeds"),
    ("zero speed", "speed = 0.0", "study.speed"),
    ("zero deadline", "detection_deadline = 0.0", "study.detection_deadline"),
    ("deadline below ts", "detection_deadline = 1e-4", "study.detection_deadline"),
    ("unknown key", "foo = 1", "study.foo"),
    ("estimate without a file", "uncertainties = ['estimate']", "study.estimate"),
    ("unknown robot", "robot = 'nosuchrobot'", "nosuchrobot"),
    ("missing robot file", "robot = 'missing-robot.toml'", "missing-robot.toml"),
    ("missing filters file", "filters_file = 'missing-filters.toml'", "missing-filters.toml"),
    ("elastic model of a rigid robot", "model = 'elastic'", "tx40"),
]


@pytest.mark.parametrize(
    ("case", "body", "named"), STUDY_KEYS, ids=[case for case, _, _ in STUDY_KEYS]
)
def test_bad_study_key_is_refused_naming_file_and_key(
    tmp_path, monkeypatch, capsys, case, body, named
):
    monkeypatch.chdir(tmp_path)
    Path("bad.toml").write_text(f"[study]\n{body}\n{SHORT_COLLISION}", encoding="utf-8")
    refused(capsys, ["study", "bad.toml", "--out", "out", "--quiet"], "bad.toml", named)
    assert not Path("out").exists()


COLLISION_KEYS = [
    ("zero collision duration", "duration = 0.0", "study.collision.duration"),
    ("collision shorter than ts", "duration = 1e-4", "study.collision.duration"),
    ("text amplitude", "amplitude = 'big'", "study.collision.amplitude"),
    ("zero amplitude", "amplitude = 0.0", "study.collision.amplitude"),
    ("unknown collision trajectory", "trajectory = 'T3'", "T3"),
    ("unknown collision uncertainty", "uncertainty = 'U9'", "U9"),
    ("unknown collision filter", "differentiation = 'D9'", "D9"),
    ("collisions past the run", "first = 9.0", "study.collision"),
    ("negative first", "first = -1.0", "study.collision.first"),
    ("unknown collision key", "force = 1.0", "study.collision.force"),
]


@pytest.mark.parametrize(
    ("case", "body", "named"), COLLISION_KEYS, ids=[case for case, _, _ in COLLISION_KEYS]
)
def test_bad_collision_key_is_refused(tmp_path, monkeypatch, capsys, case, body, named):
    monkeypatch.chdir(tmp_path)
    Path("bad.toml").write_text(f"[study]\n[study.collision]\n{body}\n", encoding="utf-8")
    refused(capsys, ["run", "bad.toml", "--out", "out", "--quiet"], "bad.toml", named)
    assert not Path("out").exists()


DOCUMENTS = [
    ("not TOML", "[study\n", "not valid TOML"),
    ("study not a table", "study = 3\n", "study"),
    ("unknown table", "[study]\n[other]\nx = 1\n", "other"),
    ("uncertainty not tables", "[study]\nuncertainty = {U3 = 3}\n", "study.uncertainty"),
    ("max_percent 100", "[study.uncertainty.U3]\nmax_percent = 100.0\n", "max_percent"),
    ("negative max_percent", "[study.uncertainty.U3]\nmax_percent = -1.0\n", "max_percent"),
    ("unknown U key", "[study.uncertainty.U3]\npercent = 1.0\n", "study.uncertainty.U3"),
]


@pytest.mark.parametrize(
    ("case", "text", "named"), DOCUMENTS, ids=[case for case, _, _ in DOCUMENTS]
)
def test_bad_document_is_refused(tmp_path, monkeypatch, capsys, case, text, named):
    monkeypatch.chdir(tmp_path)
    Path("bad.toml").write_text(text, encoding="utf-8")
    for command in ("run", "study"):
        refused(capsys, [command, "bad.toml", "--out", "out", "--quiet"], "bad.toml", named)
    assert not Path("out").exists()


def test_non_utf8_config_names_the_line_and_byte(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("latin1.toml").write_bytes("[study]\nrobot = 'caf\xe9'\n".encode("latin-1"))
    for command in ("run", "study"):
        line = refused(capsys, [command, "latin1.toml", "--quiet"], "latin1.toml", "UTF-8")
        assert "line 2" in line
        assert "0xe9" in line


@pytest.mark.parametrize("command", ["run", "study"])
def test_missing_and_folder_configs_are_named(tmp_path, monkeypatch, capsys, command):
    monkeypatch.chdir(tmp_path)
    refused(capsys, [command, "nowhere.toml", "--quiet"], "nowhere.toml")
    Path("adir").mkdir()
    refused(capsys, [command, "adir", "--quiet"], "adir")


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--seed", "-1"], "study.seed"),
        (["--robot", "nosuchrobot"], "nosuchrobot"),
        (["--robot", "missing.toml"], "missing.toml"),
    ],
    ids=["negative seed", "unknown robot", "missing robot file"],
)
def test_bad_command_line_override_is_refused(tmp_path, monkeypatch, capsys, args, named):
    monkeypatch.chdir(tmp_path)
    refused(capsys, ["study", *args, "--out", "out", "--quiet"], named)
    assert not Path("out").exists()


# --- sizes ----------------------------------------------------------------------------------

SIZES = [
    ("a hundred days", "duration = 1e7", "study.duration"),
    ("a microsecond step", "ts = 1e-6", "study.ts"),
    ("a billion draws", "monte_carlo_draws = 1000000000", "study.monte_carlo_draws"),
]


@pytest.mark.parametrize(("case", "body", "named"), SIZES, ids=[case for case, _, _ in SIZES])
def test_study_that_cannot_fit_is_refused_with_its_estimate(
    tmp_path, monkeypatch, capsys, case, body, named
):
    monkeypatch.chdir(tmp_path)
    Path("big.toml").write_text(f"[study]\n{body}\n", encoding="utf-8")
    started = time.monotonic()
    line = refused(capsys, ["study", "big.toml", "--out", "out", "--quiet"], "big.toml", named)
    # Refused from the estimate, before any co-simulation: well within a minute of model set-up.
    assert time.monotonic() - started < 60.0
    assert re.search(r"about [\d,.]+ (GB|h)", line), line
    assert not Path("out").exists()


# --- filter files ---------------------------------------------------------------------------

FILTER_FILES = [
    ("another ts", "[filters.F]\nts = 0.01\nnum = [100.0, -100.0]\n", "ts = 0.01"),
    ("not a differentiator", "[filters.F]\nnum = [1.0]\n", "G(1)"),
    ("a low-pass", "[filters.F]\nnum = [0.1]\nden = [1.0, -0.9]\n", "G(1)"),
    ("half the slope", "[filters.F]\nnum = [500.0, -500.0]\n", "low-frequency gain"),
    ("no 1/ts", "[filters.F]\nnum = [1.0, -1.0]\n", "low-frequency gain"),
    ("not TOML", "[filters.F\nnum = [1.0]\n", "not valid TOML"),
    ("no filters table", "[other]\nx = 1\n", "[filters.NAME]"),
    ("entry not a table", "[filters]\nF = 3\n", "[filters.F]"),
    ("unstable", "[filters.F]\nnum = [1000.0, -1000.0]\nden = [1.0, -2.0]\n", "[filters.F]"),
    ("text coefficient", "[filters.F]\nnum = ['a', 1.0]\n", "[filters.F]"),
    ("unknown scheme", "[filters.F]\nscheme = 'D9'\n", "[filters.F]"),
    ("name not in the file", "[filters.G]\nnum = [1000.0, -1000.0]\n", "'F'"),
]


@pytest.mark.parametrize(
    ("case", "text", "named"), FILTER_FILES, ids=[case for case, _, _ in FILTER_FILES]
)
def test_bad_filter_file_is_refused(tmp_path, monkeypatch, capsys, case, text, named):
    monkeypatch.chdir(tmp_path)
    Path("filters.toml").write_text(text, encoding="utf-8")
    Path("study.toml").write_text(
        "[study]\nfilters_file = 'filters.toml'\ndifferentiations = ['F']\n", encoding="utf-8"
    )
    line = refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], named)
    assert "filters.toml" in line or "study.toml" in line
    assert not Path("out").exists()


def test_non_utf8_filter_file_is_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("filters.toml").write_bytes(b"# caf\xe9\n[filters.F]\nnum = [1000.0, -1000.0]\n")
    Path("study.toml").write_text(
        "[study]\nfilters_file = 'filters.toml'\ndifferentiations = ['F']\n", encoding="utf-8"
    )
    refused(capsys, ["study", "study.toml", "--quiet"], "filters.toml", "UTF-8")


def test_user_differentiator_at_the_study_ts_is_accepted(tmp_path):
    """The check's reference: the backward difference written out, (q_k − q_{k−1})/T_s."""
    from workbench.study.config import StudyConfig

    path = tmp_path / "filters.toml"
    path.write_text("[filters.F]\nnum = [1000.0, -1000.0]\nts = 0.001\n", encoding="utf-8")
    config = StudyConfig(filters_file=str(path), differentiations=("F",))
    config.check()
    assert config.filters()["F"].numerator == (1000.0, -1000.0)


# --- estimates ------------------------------------------------------------------------------


def write_estimate(path: Path, robot: str, *, model: str = "rigid") -> Path:
    """An estimate.json of the catalog robot ``robot``: its true base parameters, σ = 1 %."""
    dynamic = DynamicModel(load_robot(robot), elastic=model == "elastic")
    values = np.linspace(1.0, 2.0, dynamic.n_b)
    return Estimate(
        names=dynamic.base_names,
        values=values,
        covariance=np.diag((0.01 * values) ** 2),
        residual_std=np.ones(dynamic.n),
        condition_number=10.0,
        method="ols",
        model=model,
        robot=robot,
        n_rows=1000,
    ).save(path)


def test_estimate_of_another_robot_names_both_robots_and_parameters(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    write_estimate(Path("puma.json"), "puma560")
    Path("study.toml").write_text(
        "[study]\nuncertainties = ['estimate']\nestimate = 'puma.json'\n"
        "[study.collision]\nuncertainty = 'estimate'\n",
        encoding="utf-8",
    )
    line = refused(
        capsys, ["study", "study.toml", "--out", "out", "--quiet"], "puma.json", "puma560", "tx40"
    )
    assert "only in" in line
    assert not Path("out").exists()


def test_estimate_of_the_elastic_model_is_refused_for_the_rigid_one(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    write_estimate(Path("elastic.json"), "tx40-elastic", model="elastic")
    Path("study.toml").write_text(
        "[study]\nrobot = 'tx40-elastic'\nuncertainties = ['estimate']\n"
        "estimate = 'elastic.json'\n[study.collision]\nuncertainty = 'estimate'\n",
        encoding="utf-8",
    )
    refused(capsys, ["study", "study.toml", "--quiet"], "elastic.json", "elastic", "rigid")


@pytest.mark.parametrize(
    ("case", "content", "named"),
    [
        ("not JSON", "{names: ", "broken.json"),
        ("missing field", json.dumps({"names": ["a"]}), "broken.json"),
        ("missing file", None, "broken.json"),
    ],
    ids=["not JSON", "missing field", "missing file"],
)
def test_broken_estimate_file_is_named(tmp_path, monkeypatch, capsys, case, content, named):
    monkeypatch.chdir(tmp_path)
    if content is not None:
        Path("broken.json").write_text(content, encoding="utf-8")
    Path("study.toml").write_text(
        "[study]\nuncertainties = ['estimate']\nestimate = 'broken.json'\n"
        "[study.collision]\nuncertainty = 'estimate'\n",
        encoding="utf-8",
    )
    refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], named)
    refused(capsys, ["report", "identification", "broken.json", "--out", "rep"], named)
    assert not Path("out").exists()
    assert not Path("rep").exists()


# --- robot files ----------------------------------------------------------------------------


def tx40_with(pattern: str, replacement: str) -> str:
    """The catalog TX40's file with the first match of ``pattern`` replaced."""
    text = catalog_path("tx40").read_text(encoding="utf-8")
    changed, count = re.subn(pattern, replacement, text, count=1, flags=re.MULTILINE)
    assert count == 1, pattern
    return changed


ROBOT_FILES = [
    ("negative mass", r"^M = 8\.61", "M = -8.61", "'M'"),
    ("text mass", r"^M = 8\.61", "M = 'heavy'", "'M'"),
    ("negative inertia", r"^XX = 0\.424", "XX = -0.424", "joint 1"),
    ("missing alpha", r"^alpha = 0\.0\n", "", "alpha"),
    ("unknown joint key", r"^Fs = 6\.9822", "Fs = 6.9822\nFc = 1.0", "Fc"),
    ("negative viscous friction", r"^Fv = 7\.9379", "Fv = -7.9379", "Fv"),
    ("inverted limits", r"^q_min = -3\.14\S*", "q_min = 4.0", "is empty"),
    ("negative velocity limit", r"^qd_max = 5\.00\S*", "qd_max = -5.0", "qd_max"),
    ("unknown convention", r'^convention = "modified"', 'convention = "other"', "convention"),
    ("gravity of two", r"^gravity = .*$", "gravity = [0.0, -9.81]", "gravity"),
    ("not TOML", r"^\[base\]", "[base", "not valid TOML"),
]


@pytest.mark.parametrize(
    ("case", "pattern", "replacement", "named"),
    ROBOT_FILES,
    ids=[case for case, *_ in ROBOT_FILES],
)
def test_bad_robot_file_is_refused_by_the_study(
    tmp_path, monkeypatch, capsys, case, pattern, replacement, named
):
    monkeypatch.chdir(tmp_path)
    Path("arm.toml").write_text(tx40_with(pattern, replacement), encoding="utf-8")
    Path("study.toml").write_text("[study]\nrobot = 'arm.toml'\n", encoding="utf-8")
    refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], "arm.toml", named)
    assert not Path("out").exists()


def test_non_utf8_robot_file_is_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    text = tx40_with(r"^description = .*$", "description = 'Stäubli'")
    Path("arm.toml").write_bytes(text.encode("latin-1", errors="replace"))
    Path("study.toml").write_text("[study]\nrobot = 'arm.toml'\n", encoding="utf-8")
    refused(capsys, ["study", "study.toml", "--quiet"], "arm.toml", "UTF-8")


# --- output locations -----------------------------------------------------------------------

OUT_COMMANDS = {
    "run": ["run", "study.toml"],
    "study": ["study", "study.toml"],
    "report filters": ["report", "filters"],
}


def prepare_out(kind: str) -> tuple[str, str]:
    """An output location of ``kind`` in the working folder, and what the message must name."""
    if kind == "a file":
        Path("taken").write_text("mine\n", encoding="utf-8")
        return "taken", "is a file"
    if kind == "a folder of the user's":
        Path("mine").mkdir()
        Path("mine", "notes.txt").write_text("keep me\n", encoding="utf-8")
        return "mine", "never replaced"
    if kind == "below a file":
        Path("taken").write_text("mine\n", encoding="utf-8")
        return "taken/report", "taken"
    raise AssertionError(kind)


@pytest.mark.parametrize("command", list(OUT_COMMANDS))
@pytest.mark.parametrize("kind", ["a file", "a folder of the user's", "below a file"])
def test_unusable_out_is_refused_and_left_untouched(tmp_path, monkeypatch, capsys, command, kind):
    monkeypatch.chdir(tmp_path)
    Path("study.toml").write_text(SHORT_STUDY, encoding="utf-8")
    out, named = prepare_out(kind)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    args = [*OUT_COMMANDS[command], "--out", out]
    refused(capsys, args if command == "report filters" else [*args, "--quiet"], "--out", named)
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before


def test_read_only_location_is_refused(tmp_path, monkeypatch, capsys):
    """/sys is mounted read-only (or refuses new folders) where the tests run, even for root."""
    target = Path("/sys/workbench-out")
    try:
        target.mkdir()
    except OSError:
        pass
    else:
        target.rmdir()
        pytest.skip("/sys accepts new folders here")
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, ["report", "filters", "--out", str(target)], str(target))
    assert "left as it was" in line


@pytest.fixture
def small_disk(tmp_path):
    """A real 256 kB file system (tmpfs), which a report with its figures overfills."""
    mount_point = tmp_path / "small"
    mount_point.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount_point)],
        capture_output=True,
    )
    if mounted.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root")
    yield mount_point
    subprocess.run(["umount", str(mount_point)], check=True)


def test_full_disk_is_reported_and_nothing_is_left(small_disk, monkeypatch, capsys):
    monkeypatch.chdir(small_disk)
    line = refused(capsys, ["report", "filters", "--out", "out"], "--out out", "no space")
    assert "left as it was" in line
    assert sorted(p.name for p in small_disk.iterdir()) == []


# --- complete folders, replaced whole -------------------------------------------------------


def manifest_of(folder: Path) -> dict:
    return json.loads((folder / MANIFEST).read_text(encoding="utf-8"))


def test_report_folder_has_a_manifest_of_every_file(tmp_path, monkeypatch, capsys):
    import hashlib

    monkeypatch.chdir(tmp_path)
    assert main(["report", "filters", "--out", "out"]) == 0
    manifest = manifest_of(Path("out"))
    assert manifest["status"] == "complete"
    files = {p.relative_to("out").as_posix() for p in Path("out").rglob("*") if p.is_file()}
    assert set(manifest["files"]) == files - {MANIFEST}
    for name, entry in manifest["files"].items():
        data = Path("out", name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert not list(tmp_path.glob(".out.*"))


def test_second_run_replaces_the_folder_whole(tmp_path, monkeypatch, capsys):
    """Study of T1 and T2, then of T1 only into the same folder: no T2 file is left."""
    monkeypatch.chdir(tmp_path)
    both = SHORT_STUDY.replace("trajectories = ['T1']", "trajectories = ['T1', 'T2']")
    Path("both.toml").write_text(both, encoding="utf-8")
    Path("one.toml").write_text(SHORT_STUDY, encoding="utf-8")
    assert main(["study", "both.toml", "--out", "out", "--quiet"]) == 0
    first = manifest_of(Path("out"))
    assert any("T2" in name for name in first["files"])
    assert main(["study", "one.toml", "--out", "out", "--quiet"]) == 0
    second = manifest_of(Path("out"))
    assert not [p for p in Path("out").rglob("*") if "T2" in p.name]
    assert second["config_sha256"] != first["config_sha256"]
    assert set(second["files"]) == {
        p.relative_to("out").as_posix() for p in Path("out").rglob("*") if p.is_file()
    } - {MANIFEST}


# --- interruptions: real processes killed -----------------------------------------------------


def start_run(folder: Path, out: str, *, own_group: bool = False) -> subprocess.Popen:
    """``python -m workbench run study.toml --out OUT`` in ``folder``, in the background (with
    ``own_group``, in a process group of its own, as a terminal runs a command); its temporary
    folder is one of ``folder``'s, where a killed run leaves its plant FMU's files."""
    scratch = folder / "scratch"
    scratch.mkdir(exist_ok=True)
    environment = dict(os.environ, PYTHONPATH=str(REPOSITORY), TMPDIR=str(scratch))
    return subprocess.Popen(
        [sys.executable, "-m", "workbench", "run", "study.toml", "--out", out, "--quiet"],
        cwd=folder,
        env=environment,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=own_group,
        preexec_fn=interruptible,
    )


def finish(process: subprocess.Popen, *, timeout: float = 600.0) -> tuple[int, str]:
    """Wait for ``process``; return its exit status and its stderr (pipes closed)."""
    _, err = process.communicate(timeout=timeout)
    return process.returncode, err


def wait_for(condition, *, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def staged_table_written(folder: Path, out: str) -> bool:
    return any(folder.glob(f".{out}.partial-*/tables/summary.csv"))


def report_being_drawn(folder: Path, out: str) -> bool:
    """The report's figures are being written: the tables and the Parquet signals are done.

    A signal sent while pyarrow writes Parquet may be taken by pyarrow's own SIGINT handling;
    the interruption tests signal while matplotlib draws, in the interpreter's hands."""
    return any(folder.glob(f".{out}.partial-*/figures/*.png"))


@pytest.mark.slow
def test_killed_run_keeps_the_previous_complete_folder(tmp_path):
    (tmp_path / "study.toml").write_text(SHORT_STUDY, encoding="utf-8")
    status, err = finish(start_run(tmp_path, "out"))
    assert status == 0, err
    before = manifest_of(tmp_path / "out")
    second = start_run(tmp_path, "out")
    wait_for(lambda: staged_table_written(tmp_path, "out") or second.poll() is not None)
    second.send_signal(signal.SIGKILL)
    assert finish(second)[0] == -signal.SIGKILL
    assert manifest_of(tmp_path / "out") == before
    assert list(tmp_path.glob(".out.partial-*")), "the killed run's staging folder"
    status, err = finish(start_run(tmp_path, "out"))
    assert status == 0, err
    assert not list(tmp_path.glob(".out.partial-*")), "stale staging folder removed"
    assert manifest_of(tmp_path / "out")["run_id"] != before["run_id"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["TERM", "INT"]
)
def test_interrupted_run_keeps_what_it_wrote_marked_failed(tmp_path, signum, status):
    (tmp_path / "study.toml").write_text(SHORT_STUDY, encoding="utf-8")
    run = start_run(tmp_path, "out")
    wait_for(lambda: report_being_drawn(tmp_path, "out") or run.poll() is not None)
    run.send_signal(signum)
    returned, err = finish(run)
    assert returned == status, err
    assert "Traceback" not in err
    assert "out.failed" in err
    assert not (tmp_path / "out").exists()
    failed = manifest_of(tmp_path / "out.failed")
    assert failed["status"] == "failed"
    assert "tables/summary.csv" in failed["files"]
    assert not list(tmp_path.glob(".out.partial-*"))


def children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (Linux ``/proc``)."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == pid:
                found.add(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    """``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "status", "to_group"),
    [(signal.SIGTERM, 143, False), (signal.SIGINT, 130, True)],
    ids=["TERM", "Ctrl-C to the group"],
)
def test_an_interrupted_report_stops_its_figure_worker(
    tmp_path, monkeypatch, signum, status, to_group
):
    """A report of 11 figures is drawn with a worker process (``reports.rendering``). Signalled
    while it draws (SIGTERM to the command; SIGINT to the whole process group, as Ctrl-C in a
    terminal), the command exits with the signal's status and no traceback, keeps what it
    wrote as OUT.failed, and leaves no worker behind."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "2")  # a worker whatever the machine
    study = SHORT_STUDY.replace("['T1']", "['T1', 'T2']").replace("['U1']", "['U1', 'U2']")
    (tmp_path / "study.toml").write_text(study, encoding="utf-8")
    run = start_run(tmp_path, "out", own_group=to_group)
    wait_for(lambda: report_being_drawn(tmp_path, "out") or run.poll() is not None)
    workers = children(run.pid)
    assert workers, "no worker process beside the report"
    if to_group:
        os.killpg(run.pid, signum)
    else:
        run.send_signal(signum)
    returned, err = finish(run)
    assert returned == status, err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert manifest_of(tmp_path / "out.failed")["status"] == "failed"
    assert not list(tmp_path.glob(".out.partial-*"))
    deadline = time.monotonic() + 10.0  # the pool's helper process ends once its pipe closes
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers), "a worker outlived the command"


# --- found by an independent review: more files and folders -----------------------------------


def edited_estimate(path: Path, edit) -> Path:
    """A catalog TX40 estimate (see :func:`write_estimate`) with its JSON edited by ``edit``."""
    write_estimate(path, "tx40")
    document = json.loads(path.read_text(encoding="utf-8"))
    edit(document)
    path.write_text(json.dumps(document), encoding="utf-8")
    return path


def _set(key, index, value):
    def edit(document):
        target = document[key]
        for i in index[:-1]:
            target = target[i]
        target[index[-1]] = value

    return edit


ESTIMATE_EDITS = [
    ("a value not finite", _set("values", [0], float("nan")), "field 'values'[0] = nan"),
    ("a negative variance", _set("covariance", [0, 0], -1.0), "positive semi-definite"),
    ("an asymmetric covariance", _set("covariance", [0, 1], 1e3), "not symmetric"),
    ("a repeated name", lambda d: d["names"].__setitem__(1, d["names"][0]), "repeats"),
    ("values one short", lambda d: d["values"].pop(), "field 'values' has shape"),
    ("truths three long", lambda d: d.__setitem__("true_values", [1.0] * 3), "true_values"),
    ("text values", _set("values", [2], "big"), "field 'values' must hold numbers"),
    ("not an object", lambda d: d.clear() or d.update({"x": 1}), "field 'names' is missing"),
]


@pytest.mark.parametrize(
    ("case", "edit", "named"), ESTIMATE_EDITS, ids=[case for case, _, _ in ESTIMATE_EDITS]
)
def test_inconsistent_estimate_file_is_refused(tmp_path, monkeypatch, capsys, case, edit, named):
    monkeypatch.chdir(tmp_path)
    edited_estimate(Path("bad.json"), edit)
    Path("study.toml").write_text(
        "[study]\nuncertainties = ['estimate']\nestimate = 'bad.json'\n"
        "[study.collision]\nuncertainty = 'estimate'\n",
        encoding="utf-8",
    )
    refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], "bad.json", named)
    refused(capsys, ["report", "identification", "bad.json", "--out", "rep"], "bad.json", named)
    assert not Path("out").exists() and not Path("rep").exists()


def test_non_utf8_estimate_and_identify_config_are_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    write_estimate(Path("est.json"), "tx40")
    Path("est.json").write_bytes(Path("est.json").read_bytes().replace(b'"tx40"', b'"tx\xe940"'))
    refused(capsys, ["report", "identification", "est.json", "--out", "rep"], "est.json", "UTF-8")
    Path("identify.toml").write_bytes(b"[identify]\nharmonics = 3\n# caf\xe9\n")
    refused(capsys, ["identify", "identify.toml", "--quiet"], "identify.toml", "UTF-8")


@pytest.mark.parametrize(
    ("case", "pattern", "replacement", "named"),
    [
        ("empty name", r'^name = "tx40"', 'name = ""', "'name'"),
        ("name with a space", r'^name = "tx40"', 'name = "my arm"', "'name'"),
        ("kp without ki and kd", r"^\[base\]", "[controller]\nkp = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"
         "\n[base]", "ki, kd"),
    ],
    ids=["empty name", "name with a space", "kp without ki and kd"],
)  # fmt: skip
def test_robot_file_name_and_controller_are_checked(
    tmp_path, monkeypatch, capsys, case, pattern, replacement, named
):
    monkeypatch.chdir(tmp_path)
    Path("arm.toml").write_text(tx40_with(pattern, replacement), encoding="utf-8")
    Path("study.toml").write_text(f"[study]\nrobot = 'arm.toml'\n{SHORT_COLLISION}", "utf-8")
    refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], "arm.toml", named)


def test_user_filter_named_like_a_built_in_is_refused(tmp_path, monkeypatch, capsys):
    """A [filters.D1] would be reported as the paper's D1 (11): refused, not silently used."""
    monkeypatch.chdir(tmp_path)
    Path("filters.toml").write_text("[filters.D1]\nnum = [500.0, 0.0, -500.0]\n", "utf-8")
    Path("study.toml").write_text("[study]\nfilters_file = 'filters.toml'\n", encoding="utf-8")
    refused(capsys, ["study", "study.toml", "--out", "out", "--quiet"], "[filters.D1]", "built-in")


def test_out_inside_another_runs_folder_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report", "filters", "--out", "first"]) == 0
    capsys.readouterr()
    refused(capsys, ["report", "filters", "--out", "first/nested"], "first/nested", "inside")
    assert not Path("first/nested").exists()


def test_fmu_build_does_not_replace_a_file_that_is_not_an_fmu(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("notes.txt").write_text("keep me\n", encoding="utf-8")
    refused(capsys, ["fmu", "build", "tx40", "-o", "notes.txt"], "notes.txt", "not an FMU")
    assert Path("notes.txt").read_text(encoding="utf-8") == "keep me\n"


CAMPAIGN_STUDY = "[study]\nduration = 1.0\ntrajectories = ['T1']\nmonte_carlo_draws = 5\n"


@pytest.mark.parametrize(
    ("case", "campaign", "named"),
    [
        ("a float range of one value", "kappa = {start = 1e-6, stop = 1e-6, num = 3}", "repeats"),
        ("an integer range of step 0", "seeds = {start = 0, count = 3, step = 0}", "seeds.step"),
        ("a billion seeds", "seeds = {start = 0, count = 1000000000}", "at most 100,000"),
    ],
    ids=["float range of one value", "integer range of step 0", "a billion seeds"],
)
def test_campaign_range_that_repeats_or_cannot_run_is_refused(
    tmp_path, monkeypatch, capsys, case, campaign, named
):
    monkeypatch.chdir(tmp_path)
    Path("c.toml").write_text(f"{CAMPAIGN_STUDY}[campaign]\n{campaign}\n", encoding="utf-8")
    started = time.monotonic()
    refused(capsys, ["campaign", "c.toml", "--out", "out", "--dry-run"], "c.toml", named)
    assert time.monotonic() - started < 30.0  # refused, not expanded


@pytest.mark.parametrize("kind", ["a study's folder", "a folder of the user's"])
def test_campaign_out_that_is_not_a_campaigns_folder_is_refused(
    tmp_path, monkeypatch, capsys, kind
):
    monkeypatch.chdir(tmp_path)
    Path("c.toml").write_text(f"{CAMPAIGN_STUDY}[campaign]\nseeds = [0]\n", encoding="utf-8")
    Path("out").mkdir()
    if kind == "a study's folder":
        Path("out", MANIFEST).write_text('{"status": "complete"}\n', encoding="utf-8")
        named = "folder of a workbench run"
    else:
        named = "not a campaign's"
    Path("out", "summary.csv").write_text("mine\n", encoding="utf-8")
    refused(capsys, ["campaign", "c.toml", "--out", "out", "--quiet"], "--out out", named)
    assert Path("out", "summary.csv").read_text(encoding="utf-8") == "mine\n"
