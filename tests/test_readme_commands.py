"""The README's commands as a user types them: the installed console script ``workbench``, run by
the shell in a temporary folder (slow: real identifications and studies)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
WORKBENCH = shutil.which("workbench")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(WORKBENCH is None, reason="the console script is installed by pip"),
]


def readme_block(heading: str) -> list[str]:
    """The command lines of the first ``bash`` block after ``heading`` in the README."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    after = text[text.index(heading) :]
    block = re.search(r"```bash\n(.*?)```", after, flags=re.DOTALL).group(1)
    return [line for line in block.splitlines() if line.strip() and not line.startswith("#")]


def shell(line: str, cwd: Path) -> subprocess.CompletedProcess:
    """One command line in bash, as typed; it must succeed."""
    done = subprocess.run(
        ["bash", "-c", line], cwd=cwd, env=dict(os.environ), capture_output=True, text=True,
        timeout=900, check=False,
    )  # fmt: skip
    assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    return done


def test_the_three_uses_as_written(tmp_path):
    """Every line of the README's "three uses" block, in order, in an empty folder: each exits
    0 and leaves what the README says (estimate.json and .csv, the two reports, the FMU, the
    swap-in report whose study ran U1 and the estimate on the external FMU)."""
    lines = readme_block("## The three uses, each as a command")
    assert len(lines) == 6 and all(line.startswith(("workbench", "printf")) for line in lines)
    for line in lines:
        shell(line, tmp_path)
    for name in (
        "identification-out/estimate.json", "identification-out/estimate.csv",
        "identification-report/report.html", "bode-report/report.html", "tx40.fmu",
        "swap-report/report.html",
    ):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    summary = pd.read_csv(tmp_path / "swap-report" / "tables" / "summary.csv")
    assert set(summary["uncertainty"]) == {"U1", "estimate"}


STUDY = """[study]
robot = "puma560"
trajectories = ["T2"]
uncertainties = ["U3"]
differentiations = ["D1", "smooth"]
filters_file = "filters/smooth.toml"
bounds_from = "{bounds}"
duration = 2.0
monte_carlo_draws = 10
observer_gains = [30.0]
observer_kappas = []
observer_speeds = []
[study.uncertainty.U3]
max_percent = 10.0
[study.collision]
trajectory = "T2"
uncertainty = "U3"
first = 0.3
spacing = 0.25
duration = 0.2
"""
FILTERS = '[filters.smooth]\nscheme = "D2"\nwc = 300.0\n'


def _study(tmp_path: Path, bounds: str) -> pd.DataFrame:
    """``workbench study conf/study.toml`` from another folder: the filters_file is the one
    beside the configuration."""
    conf = tmp_path / "conf"
    (conf / "filters").mkdir(parents=True, exist_ok=True)
    (conf / "filters" / "smooth.toml").write_text(FILTERS)
    (conf / f"study-{bounds}.toml").write_text(STUDY.format(bounds=bounds))
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    shell(f"workbench study ../conf/study-{bounds}.toml --out out-{bounds} --quiet", work)
    return pd.read_csv(work / f"out-{bounds}" / "summary.csv")


def test_study_on_puma560_t2_with_user_filter_and_uncertainty(tmp_path):
    """The study in closed loop on puma560 along T2, with a user U-configuration (U3, 10 %), a
    user filter of a filters_file beside the configuration, and bounds_from = "reference"
    against "estimated": every configuration's rows are there (6 axes, both filters, U3), and
    bounds_from changes the differentiation envelope (the key is not inert) but not δτ^d."""
    reference = _study(tmp_path, "reference")
    estimated = _study(tmp_path, "estimated")
    direct = reference[reference["detector"].str.startswith("direct")]
    assert set(direct["trajectory"]) == {"T2"} and set(direct["uncertainty"]) == {"U3"}
    assert set(direct["differentiation"]) == {"D1", "smooth"} and direct["axis"].max() == 6
    keys = ["differentiation", "axis", "detector"]
    both = reference.merge(estimated, on=keys, suffixes=("_ref", "_est"))
    pd.testing.assert_series_equal(
        both["dtau_d_max_ref"], both["dtau_d_max_est"], check_names=False
    )
    assert (both["env_d_max_ref"] != both["env_d_max_est"]).any()


def test_fmi3_plant_and_a_local_cluster_campaign(tmp_path):
    """Our plant built as an FMI 3.0 FMU with array variables, checked, and swapped in by a
    two-run campaign on a Dask LocalCluster of 2 workers (``campaign --executor dask --workers
    2``): both runs' rows, on 6 axes."""
    shell("workbench fmu build tx40 --fmi-version 3.0 --array-variables -o arm3.fmu", tmp_path)
    assert "arm3.fmu" in shell("workbench fmu check arm3.fmu", tmp_path).stdout
    (tmp_path / "campaign.toml").write_text(
        "[study]\nduration = 1.0\nmonte_carlo_draws = 5\n[campaign]\n"
        'trajectories = ["T1"]\nuncertainties = ["U1"]\ndifferentiations = ["D1"]\n'
        "seeds = [0, 1]\n"
        '[[campaign.fmu]]\npath = "arm3.fmu"\nrobot = "tx40"\n'
    )
    shell(
        "workbench campaign campaign.toml --executor dask --workers 2 --out campaign-out --quiet",
        tmp_path,
    )
    summary = pd.read_csv(tmp_path / "campaign-out" / "summary.csv")
    assert sorted(set(summary["seed"])) == [0, 1] and summary["axis"].max() == 6


def test_swap_in_of_a_renamed_fmu_with_its_map(tmp_path):
    """The README's swap-in of an external FMU with other variable names: our FMU built by the
    command line, rewritten with other names and without tau_ext
    (:func:`tests.test_fmu_swap_in.rename_and_drop_tau_ext`), checked with its map (exit 0,
    every variable provided) and driven by ``workbench study`` from a configuration in another
    folder that names the FMU and the map beside it."""
    from tests.test_fmu_swap_in import MAP_TOML, rename_and_drop_tau_ext, rewrite_fmu

    plant = tmp_path / "plant"
    plant.mkdir()
    shell("workbench fmu build tx40 -o ours.fmu", plant)
    rewrite_fmu(plant / "ours.fmu", plant / "their_arm.fmu", rename_and_drop_tau_ext)
    (plant / "their-map.toml").write_text(MAP_TOML)
    check = shell("workbench fmu check their_arm.fmu --map their-map.toml", plant)
    assert "drive1.torque" in check.stdout
    (plant / "swap.toml").write_text(
        '[study]\nfmu = "their_arm.fmu"\nmap = "their-map.toml"\ntrajectories = ["T1"]\n'
        'uncertainties = ["U1"]\ndifferentiations = ["D1"]\nduration = 2.0\n'
        "monte_carlo_draws = 5\nobserver_gains = [30.0]\nobserver_kappas = []\n"
        "observer_speeds = []\n[study.collision]\nfirst = 0.3\nspacing = 0.25\nduration = 0.2\n"
    )
    shell("workbench study plant/swap.toml --out swap-out --quiet", tmp_path)
    summary = pd.read_csv(tmp_path / "swap-out" / "summary.csv")
    assert summary["axis"].max() == 6 and set(summary["uncertainty"]) == {"U1"}


def test_elastic_fmi3_plant_in_the_study(tmp_path):
    """The elastic tx40 built as an FMI 3.0 FMU (scalar variables) and driven by the elastic
    study (both formulations and the observer) through ``workbench run``: the report is written
    and both formulations' rows are there on 6 axes."""
    shell("workbench fmu build tx40-elastic --elastic --fmi-version 3.0 -o elastic3.fmu", tmp_path)
    (tmp_path / "elastic.toml").write_text(
        '[study]\nrobot = "tx40-elastic"\nmodel = "elastic"\nfmu = "elastic3.fmu"\n'
        'trajectories = ["T1"]\nuncertainties = ["U1"]\ndifferentiations = ["D1"]\n'
        "duration = 2.0\nmonte_carlo_draws = 5\nobserver_gains = [30.0]\nobserver_kappas = []\n"
        "observer_speeds = []\n[study.collision]\nfirst = 0.3\nspacing = 0.25\nduration = 0.2\n"
    )
    shell("workbench run elastic.toml --out elastic-report --quiet", tmp_path)
    assert (tmp_path / "elastic-report" / "report.html").is_file()
    summary = pd.read_csv(tmp_path / "elastic-report" / "tables" / "summary.csv")
    assert set(summary["detector"]) == {"direct-fl1-D1", "direct-fl2-D1", "observer-K30"}
    assert summary["axis"].max() == 6
