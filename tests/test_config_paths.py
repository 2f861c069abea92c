"""Paths inside configuration files are taken from the folder of the file that names them.

Reference: where the files are put. Every reader is run from another working directory than the
configuration's folder, so that a path taken from the working directory would name nothing.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from identification import load_robot
from workbench.campaign.spec import campaign_from_file
from workbench.identify.config import load_identify_config
from workbench.study.config import StudyConfig

AWKWARD = Path(__file__).parent / "robots" / "awkward_arm.urdf"
FILTERS = "[filters.smooth]\nnum = [100.0, -100.0]\nden = [1.0, -0.9]\n"


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A configuration folder ``conf/`` with the files it names, and the working directory in
    a sibling folder ``work/``."""
    folder = tmp_path / "conf"
    (folder / "data").mkdir(parents=True)
    (folder / "data" / "filters.toml").write_text(FILTERS)
    shutil.copy(AWKWARD, folder / "data" / "arm.urdf")
    (folder / "data" / "arm.toml").write_text('urdf = "arm.urdf"\ntip = "link2"\n')
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return folder


STUDY = """[study]
robot = "data/arm.toml"
fmu = "data/plant.fmu"
map = "data/plant-map.toml"
uncertainties = ["estimate"]
estimate = "data/estimate.json"
filters_file = "data/filters.toml"
differentiations = ["smooth"]
"""


def test_study_paths_are_taken_from_the_config_folder(elsewhere):
    """fmu, map, estimate, filters_file and a robot file: each the file in ``conf/data/``."""
    path = elsewhere / "study.toml"
    path.write_text(STUDY)
    config = StudyConfig.from_file(path)
    for key, name in (
        ("robot", "arm.toml"), ("fmu", "plant.fmu"), ("map", "plant-map.toml"),
        ("estimate", "estimate.json"), ("filters_file", "filters.toml"),
    ):  # fmt: skip
        assert Path(getattr(config, key)) == elsewhere / "data" / name, key
    assert load_robot(config.robot).n == 2  # the robot file's own urdf = taken from its folder
    assert set(config.filters()) == {"smooth"}


def test_study_text_read_by_the_commands_resolves_the_same(elsewhere):
    """from_text with the file's folder (what ``workbench study`` and ``workbench run`` pass)
    gives the same configuration as from_file; without a folder the paths stay as written."""
    path = elsewhere / "study.toml"
    path.write_text(STUDY.replace('filters_file = "data/filters.toml"\n', "").replace(
        'differentiations = ["smooth"]\n', ""
    ))  # fmt: skip
    read = StudyConfig.from_text(path.read_text(), source=str(path), folder=path.parent)
    assert read == StudyConfig.from_file(path)
    as_given = StudyConfig.from_text(path.read_text(), source=str(path))
    assert as_given.fmu == "data/plant.fmu" and as_given.robot == "data/arm.toml"


def test_absolute_paths_and_catalog_names_are_kept(elsewhere):
    """An absolute path is the file it names; ``robot = "tx40"`` is the catalog robot (no file
    of that name beside the configuration)."""
    path = elsewhere / "study.toml"
    fmu = elsewhere / "data" / "plant.fmu"
    path.write_text(f'[study]\nrobot = "tx40"\nfmu = "{fmu}"\n')
    config = StudyConfig.from_file(path)
    assert config.robot == "tx40" and Path(config.fmu) == fmu


def test_a_bad_filters_file_is_named_as_found(elsewhere):
    """A missing filters_file is refused naming the path taken from the config's folder."""
    path = elsewhere / "study.toml"
    path.write_text('[study]\nfilters_file = "nowhere.toml"\n')
    from filters.errors import ConfigError

    with pytest.raises(ConfigError, match=r"study\.filters_file.*conf/nowhere\.toml"):
        StudyConfig.from_file(path)


def test_campaign_paths_are_taken_from_the_campaign_folder(elsewhere):
    """A campaign's robot files, [[campaign.fmu]] path and map, and its [study] files: each the
    file beside the campaign (made absolute by the runs)."""
    path = elsewhere / "campaign.toml"
    path.write_text(
        '[study]\nfilters_file = "data/filters.toml"\ndifferentiations = ["smooth"]\n'
        '[campaign]\nrobots = ["data/arm.toml", "tx40"]\ntrajectories = ["T1"]\n'
        'uncertainties = ["U1"]\n[[campaign.fmu]]\npath = "data/plant.fmu"\n'
        'map = "data/plant-map.toml"\nrobot = "data/arm.toml"\n'
    )
    campaign = campaign_from_file(path)
    plants = {run.plant for run in campaign.runs}
    data = (elsewhere / "data").resolve()
    robots = sorted(plant.robot for plant in plants)
    assert robots == sorted([str(data / "arm.toml"), "tx40", str(data / "arm.toml")])
    external = [plant for plant in plants if plant.fmu]
    assert [(p.fmu, p.map) for p in external] == [
        (str(data / "plant.fmu"), str(data / "plant-map.toml"))
    ]


def test_identify_robot_file_is_taken_from_the_config_folder(elsewhere):
    """[identify] robot (a file) and data paths from the configuration's folder."""
    path = elsewhere / "identify.toml"
    path.write_text('[identify]\nrobot = "data/arm.toml"\ndata = "data/run.csv"\n')
    options = load_identify_config(path)
    assert Path(options.robot) == elsewhere / "data" / "arm.toml"
    assert options.data == elsewhere / "data" / "run.csv"
