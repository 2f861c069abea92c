"""Swap-in of an external plant FMU: a second FMU with other names (made here from ours by
renaming its variables and dropping its tau_ext inputs), a mapping file, the check report and
the refusals."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy.validation import validate_fmu
from pandas.testing import assert_frame_equal

from fmus.build import build_plant_fmu
from fmus.check import check_fmu
from fmus.errors import FMUFileError
from fmus.variables import read_variable_map
from identification import DynamicModel, load_robot
from workbench.cli import main
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.sensors import ExternalTorque
from workbench.simulation.trajectories import SinusoidalTrajectory

RENAMES = {
    "tau_m": "drive{j}.torque",
    "q": "joint{j}.angle",
    "qd": "joint{j}.speed",
    "qdd": "joint{j}.accel",
    "q0": "joint{j}.angle_start",
}
MAP_TOML = "[variables]\n" + "".join(f'{ours} = "{theirs}"\n' for ours, theirs in RENAMES.items())


def rewrite_fmu(source, target, edit) -> None:
    """Copy an FMU, passing its parsed modelDescription.xml through ``edit(root)``."""
    with zipfile.ZipFile(source) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    root = ET.fromstring(members.pop("modelDescription.xml"))
    edit(root)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", ET.tostring(root, encoding="unicode"))
        for name, data in members.items():
            archive.writestr(name, data)


def rename_and_drop_tau_ext(root) -> None:
    variables = root.find("ModelVariables")
    new_index = {}
    for index, variable in enumerate(list(variables), start=1):
        match = re.fullmatch(r"(\w+)\[(\d+)\]", variable.get("name"))
        block, j = (match.group(1), match.group(2)) if match else (None, None)
        if block == "tau_ext":
            variables.remove(variable)
            continue
        if block in RENAMES:
            variable.set("name", RENAMES[block].format(j=j))
        new_index[index] = len(new_index) + 1
    for unknown in root.iter("Unknown"):
        unknown.set("index", str(new_index[int(unknown.get("index"))]))
        if unknown.get("dependencies"):
            kept = [
                new_index[int(d)]
                for d in unknown.get("dependencies").split()
                if int(d) in new_index
            ]
            unknown.set("dependencies", " ".join(map(str, kept)))


@pytest.fixture(scope="session")
def plants(tmp_path_factory):
    """Our tx40 plant, the renamed one without tau_ext, and the mapping file."""
    folder = tmp_path_factory.mktemp("swap")
    ours = build_plant_fmu(load_robot("tx40"))
    theirs = folder / "external_arm.fmu"
    rewrite_fmu(ours, theirs, rename_and_drop_tau_ext)
    mapping = folder / "map.toml"
    mapping.write_text(MAP_TOML)
    return ours, theirs, mapping


def test_renamed_fmu_is_itself_a_valid_fmu(plants):
    assert validate_fmu(str(plants[1])) == []


def test_check_without_map_says_what_is_missing(plants, capsys):
    report = check_fmu(plants[1])
    assert not report.usable
    assert "q[1]" in report.problems[0]
    assert main(["fmu", "check", str(plants[1])]) == 2
    assert "NOT usable" in capsys.readouterr().out


def test_check_with_map_finds_every_variable(plants, capsys):
    _, theirs, mapping = plants
    report = check_fmu(theirs, mapping=read_variable_map(mapping))
    assert report.usable and report.n_axes == 6 and not report.elastic
    names = {ours: their for ours, their, _, _ in report.provided}
    assert names["tau_m[3]"] == "drive3.torque" and names["q0[6]"] == "joint6.angle_start"
    assert report.missing == tuple(f"tau_ext[{j}]" for j in range(1, 7))
    assert any("added to the motor torque" in note for note in report.notes)
    assert main(["fmu", "check", str(theirs), "--map", str(mapping)]) == 0
    assert "drive1.torque … drive6.torque" in capsys.readouterr().out


def test_swapped_in_fmu_gives_the_same_run(plants):
    """Reference: the same closed loop on our FMU. Bit-identical: the rigid plant sees
    τ_m + τ_ext either way (x + 0 = x in floating point)."""
    ours, theirs, mapping = plants
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains_from_model(DynamicModel(load_robot("tx40"), evaluation="mapped")),
        duration=0.6,
        collisions=(ExternalTorque(axis=3, amplitude=2.0, start=0.2, duration=0.2),),
    )
    expected = simulate_closed_loop(ours, config).to_frame()
    swapped = simulate_closed_loop(theirs, config, mapping=read_variable_map(mapping))
    assert_frame_equal(swapped.to_frame(), expected, check_exact=True)


def test_map_with_unknown_name_is_refused(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text('[variables]\ntorque = "x"\n')
    with pytest.raises(FMUFileError, match="unknown variable 'torque'"):
        read_variable_map(path)


def test_coarse_default_step_is_noted(plants, tmp_path):
    def coarse(root):
        root.find("DefaultExperiment").set("stepSize", "0.01")

    rewrite_fmu(plants[0], tmp_path / "coarse.fmu", coarse)
    notes = check_fmu(tmp_path / "coarse.fmu").notes
    assert any("coarser than the 0.001 s communication step" in note for note in notes)


def _model_exchange_only(root):
    cs = root.find("CoSimulation")
    root.remove(cs)
    root.insert(0, ET.Element("ModelExchange", modelIdentifier=cs.get("modelIdentifier")))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_model_exchange_only, "no co-simulation interface"),
        (
            lambda root: root.find("CoSimulation").set("modelIdentifier", "other"),
            "no binary for this platform",
        ),
        (lambda root: root.set("fmiVersion", "1.0"), "FMI 1.0|invalid modelDescription"),
    ],
)
def test_unusable_fmus_are_refused_with_a_clear_message(plants, tmp_path, edit, message):
    rewrite_fmu(plants[0], tmp_path / "bad.fmu", edit)
    with pytest.raises(FMUFileError, match=message):
        check_fmu(tmp_path / "bad.fmu")


def test_not_a_zip_is_refused(tmp_path):
    (tmp_path / "plain.fmu").write_text("not a zip")
    with pytest.raises(FMUFileError, match="not a valid zip"):
        check_fmu(tmp_path / "plain.fmu")


def test_cli_builds_an_fmu(tmp_path, capsys):
    target = tmp_path / "out" / "tx40.fmu"
    assert main(["fmu", "build", "tx40", "-o", str(target)]) == 0
    assert capsys.readouterr().out.strip() == str(target)
    assert check_fmu(target).usable


@pytest.fixture(scope="module")
def fmi3_plants(tmp_path_factory):
    """Our tx40 plant in FMI 3.0 with scalar variables, with array variables, and the array
    FMU rewritten without its tau_ext input (the master then adds τ_ext to τ_m)."""
    folder = tmp_path_factory.mktemp("fmi3")
    robot = load_robot("tx40")
    scalars = build_plant_fmu(robot, fmi_version="3.0")
    arrays = build_plant_fmu(robot, fmi_version="3.0", array_variables=True)
    without = folder / "arrays_without_tau_ext.fmu"
    rewrite_fmu(arrays, without, _drop_array_tau_ext)
    return scalars, arrays, without


def _drop_array_tau_ext(root) -> None:
    variables = root.find("ModelVariables")
    tau_ext = next(v for v in variables if v.get("name") == "tau_ext")
    variables.remove(tau_ext)
    for unknown in root.find("ModelStructure"):
        kept = [
            d for d in unknown.get("dependencies", "").split() if d != tau_ext.get("valueReference")
        ]
        if unknown.get("dependencies") is not None:
            unknown.set("dependencies", " ".join(kept))


@pytest.mark.parametrize("native", [True, False], ids=["native-stepper", "ctypes"])
@pytest.mark.parametrize("which", [1, 2], ids=["arrays", "arrays-without-tau_ext"])
def test_fmi3_array_variables_are_driven(fmi3_plants, monkeypatch, native, which):
    """Our plant as an FMI 3.0 FMU whose blocks are array variables (tau_m of dimension 6, …),
    valid for fmpy: fmu check finds tau_m[1..6] as the elements of one value reference, and the
    closed loop on it (native stepper or ctypes calls; with its tau_ext, or without, where τ_ext
    is added to τ_m) is bit-identical to the same loop on the FMU of scalar variables."""
    scalars, plant = fmi3_plants[0], fmi3_plants[which]
    assert validate_fmu(str(plant)) == []
    report = check_fmu(plant)
    references = {name: reference for name, _, reference, _ in report.provided}
    assert report.usable and references["tau_m[4]"] == references["tau_m[1]"]
    config = ClosedLoopConfig(  # offsets: the q0 array is set too
        trajectory=SinusoidalTrajectory(offset=(0.1, -0.2, 0.3, 0.1, -0.1, 0.2)),
        gains=gains_from_model(DynamicModel(load_robot("tx40"), evaluation="mapped")),
        duration=0.6,
        collisions=(ExternalTorque(axis=2, amplitude=2.0, start=0.2, duration=0.2),),
    )
    if not native:  # both FMUs then stepped by ctypes calls, the loop in numpy
        monkeypatch.setattr("fmus.fmi_calls.stepper3_function", lambda: None)
    expected = simulate_closed_loop(scalars, config).to_frame()
    assert expected["q1"].iloc[0] == 0.1
    assert_frame_equal(simulate_closed_loop(plant, config).to_frame(), expected, check_exact=True)


def test_fmi3_array_start_values_are_set_whole(fmi3_plants):
    """Start values of an array variable: all of them by its name, some by element (the rest
    keep the declared start 0), too few by name refused; an undeclared value reference inside
    an array block is refused by the FMU itself."""
    from fmpy.fmi1 import FMICallException

    from fmus.driver import FMUDriver

    arrays = fmi3_plants[1]
    starts = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    for given, expected in (({"q0": starts}, starts), ({"q0[2]": 0.5}, [0, 0.5, 0, 0, 0, 0])):
        driver = FMUDriver(arrays, n_steps=2, start_values=given)
        try:
            assert list(driver.outputs[0, driver.columns("q")]) == expected
            with pytest.raises(FMICallException):
                driver._fmu.getFloat64([1])
        finally:
            driver.close()
    with pytest.raises(FMUFileError, match=r"'q0' of shape \(6,\) started with 1 value"):
        FMUDriver(arrays, n_steps=2, start_values={"q0": 0.5})


def test_fmi3_array_of_another_length_is_refused(fmi3_plants, tmp_path):
    def seven(root):
        q = next(v for v in root.find("ModelVariables") if v.get("name") == "qd")
        q.find("Dimension").set("start", "7")

    rewrite_fmu(fmi3_plants[1], tmp_path / "seven.fmu", seven)
    report = check_fmu(tmp_path / "seven.fmu")
    assert any("whole array, of 6 elements, in order" in p for p in report.problems)


def test_fmi3_array_elements_out_of_order_are_refused(tmp_path):
    """A map that sends our tau_m[1], tau_m[2] to the array's elements 2, 1: fmu check and the
    driver refuse it (a block is driven from a whole array in order), naming the variables."""
    from fmus.driver import FMUDriver

    arrays = build_plant_fmu(load_robot("tx40"), fmi_version="3.0", array_variables=True)
    path = tmp_path / "swap.toml"
    path.write_text('[variables]\n"tau_m[1]" = "tau_m[2]"\n"tau_m[2]" = "tau_m[1]"\n')
    mapping = read_variable_map(path)
    report = check_fmu(arrays, mapping=mapping)
    message = r"our tau_m\[1\.\.6\] map to tau_m\[2\], tau_m\[1\], tau_m\[3\]"
    assert not report.usable and any(re.search(message, p) for p in report.problems)
    with pytest.raises(FMUFileError, match=message):
        FMUDriver(arrays, n_steps=10, mapping=mapping)
