"""The catalogue of bad FMUs, maps and output locations: each refused with one typed line.

Every case is made broken on purpose from the project's real tx40 plant FMU (built once per
module through ``workbench fmu build tx40 -o``): archives without their model description, with
malformed or edited XML, truncated, empty or foreign shared libraries, duplicated value
references, renamed or missing variables; maps that are not TOML, name variables the FMU lacks
or alias two of ours to one of theirs; ``-o`` locations that cannot be written. Each is run
through the real command line: in-process (``workbench.cli.main``) where only parsing is
involved, as a child ``python -m workbench`` where loading the binary could crash the process.
Each asserts exit status 2, no traceback, one line on stderr, and the names of the file and
of the variable or field in it.

Then: the README's own map examples work (read from the README text), the cache rebuilds a
damaged cached FMU, and a study on an external FMU whose step fails halfway stops with the
FMU, the time and the values.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pandas.testing import assert_frame_equal

from fmus.build import build_plant_fmu, platform_folder
from fmus.check import check_fmu
from fmus.shared_library import shared_library_problem
from fmus.variables import read_variable_map
from identification import DynamicModel, load_robot
from identification.toolchain import INTEGRITY_SUFFIX, cache_problem
from tests.helpers import zero_text
from workbench.cli import main
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.trajectories import SinusoidalTrajectory

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = f"binaries/{platform_folder('2.0')}/tx40_rigid_plant.so"


@pytest.fixture(scope="module")
def base(tmp_path_factory, compiled_cache) -> Path:
    """The real tx40 plant FMU, built once through the command line."""
    target = tmp_path_factory.mktemp("catalogue") / "tx40.fmu"
    assert main(["fmu", "build", "tx40", "-o", str(target)]) == 0
    return target


@pytest.fixture(scope="module")
def gains(compiled_cache):
    """The tx40's PID gains (from its model), for the closed loops of this module."""
    return gains_from_model(DynamicModel(load_robot("tx40"), evaluation="mapped"))


# --- making broken FMUs -------------------------------------------------------------------


def members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_zip(target: Path, content: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in content.items():
            archive.writestr(name, data)
    return target


def with_xml(edit: Callable[[ET.Element], None]):
    """A maker of an FMU whose modelDescription.xml went through ``edit(root)``."""

    def make(fmu: Path, target: Path) -> Path:
        content = members(fmu)
        root = ET.fromstring(content["modelDescription.xml"])
        edit(root)
        content["modelDescription.xml"] = ET.tostring(root)
        return write_zip(target, content)

    return make


def with_members(edit: Callable[[dict[str, bytes]], None]):
    """A maker of an FMU whose archive members (name → bytes) went through ``edit``."""

    def make(fmu: Path, target: Path) -> Path:
        content = members(fmu)
        edit(content)
        return write_zip(target, content)

    return make


def with_library(edit: Callable[[bytes], bytes]):
    """A maker of an FMU whose shared library went through ``edit(data) -> data``."""
    return with_members(lambda content: content.update({LIBRARY: edit(content[LIBRARY])}))


def variable(root: ET.Element, name: str) -> ET.Element:
    return next(v for v in root.iter("ScalarVariable") if v.get("name") == name)


def rename(root: ET.Element, old: str, new: str) -> None:
    variable(root, old).set("name", new)


def rename_block(root: ET.Element, block: str, template: str) -> None:
    for j in range(1, 7):
        rename(root, f"{block}[{j}]", template.format(j=j))


def drop_variable(root: ET.Element, name: str) -> None:
    """Remove a variable and renumber the model structure's indices."""
    variables = root.find("ModelVariables")
    dropped = list(variables).index(variable(root, name)) + 1
    variables.remove(variable(root, name))

    def renumber(index: str) -> str:
        return str(int(index) - (int(index) > dropped))

    for unknown in list(root.iter("Unknown")):
        if int(unknown.get("index")) == dropped:
            for parent in root.find("ModelStructure"):
                if unknown in list(parent):
                    parent.remove(unknown)
            continue
        unknown.set("index", renumber(unknown.get("index")))
        kept = [d for d in (unknown.get("dependencies") or "").split() if int(d) != dropped]
        if unknown.get("dependencies") is not None:
            unknown.set("dependencies", " ".join(renumber(d) for d in kept))


def share_reference(root: ET.Element, name: str, with_name: str) -> None:
    variable(root, name).set("valueReference", variable(root, with_name).get("valueReference"))


def model_exchange_only(root: ET.Element) -> None:
    cs = root.find("CoSimulation")
    root.remove(cs)
    root.insert(0, ET.Element("ModelExchange", modelIdentifier=cs.get("modelIdentifier")))


def patch(data: bytes, offset: int, fmt: str, value: int) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, offset, value)
    return bytes(out)


def move_binaries(content: dict[str, bytes], folder: str, extension: str) -> None:
    library = content.pop(LIBRARY)
    content[f"binaries/{folder}/tx40_rigid_plant{extension}"] = library


def corrupt_compressed_library(fmu: Path, target: Path) -> Path:
    """Flip bytes inside the compressed library: the archive's CRC check fails on reading."""
    data = bytearray(fmu.read_bytes())
    with zipfile.ZipFile(fmu) as archive:
        info = archive.getinfo(LIBRARY)
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for offset in range(start + 100, start + 200):
        data[offset] ^= 0xFF
    target.write_bytes(bytes(data))
    return target


def text_file(text: str | bytes):
    def make(fmu: Path, target: Path) -> Path:
        target.write_bytes(text if isinstance(text, bytes) else text.encode())
        return target

    return make


# --- the catalogue --------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One bad input: how to make it, the command line, and what its error must name.

    ``make(base, folder) -> argv`` builds the broken file(s) in ``folder``; ``names`` must all
    appear in the one stderr line; ``child`` runs the command as ``python -m workbench``.
    """

    id: str
    make: Callable[[Path, Path], list[str]]
    names: tuple[str, ...]
    child: bool = False


def bad_fmu(name: str, maker, *, child: bool = False, names: tuple[str, ...] = ()) -> Case:
    """``fmu check`` on an FMU made by ``maker(base, target)``; the error names the file."""

    def make(fmu: Path, folder: Path) -> list[str]:
        return ["fmu", "check", str(maker(fmu, folder / f"{name}.fmu"))]

    return Case(name, make, (f"{name}.fmu", *names), child)


def bad_map(name: str, text: str | bytes, *names: str) -> Case:
    """``fmu check`` of the real FMU with the map ``text``; the error names the map file."""

    def make(fmu: Path, folder: Path) -> list[str]:
        path = folder / f"{name}.toml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        return ["fmu", "check", str(fmu), "--map", str(path)]

    return Case(f"map-{name}", make, (f"{name}.toml", *names))


def bad_output(name: str, target: Callable[[Path], Path], *names: str) -> Case:
    """``fmu build tx40 -o TARGET``; the error names the target."""

    def make(fmu: Path, folder: Path) -> list[str]:
        path = target(folder)
        return ["fmu", "build", "tx40", "-o", str(path)]

    return Case(f"output-{name}", make, names)


def _file_in(folder: Path, name: str, text: str = "x") -> Path:
    (folder / name).write_text(text)
    return folder / name


def _folder_in(folder: Path, name: str) -> Path:
    (folder / name).mkdir(exist_ok=True)
    return folder / name


ARCHIVES = [
    bad_fmu("not-a-zip", text_file("this is not an FMU"), names=("not a valid zip",)),
    bad_fmu("empty-file", text_file(b""), names=("not a valid zip",)),
    Case(
        "missing-file",
        lambda fmu, folder: ["fmu", "check", str(folder / "absent.fmu")],
        ("absent.fmu", "no such file"),
    ),
    Case(
        "directory",
        lambda fmu, folder: ["fmu", "check", str(_folder_in(folder, "folder.fmu"))],
        ("folder.fmu", "is a directory"),
    ),
    bad_fmu(
        "no-model-description",
        with_members(lambda content: content.pop("modelDescription.xml")),
        names=("modelDescription.xml",),
    ),
    bad_fmu(
        "malformed-xml",
        with_members(
            lambda content: content.update(
                {"modelDescription.xml": content["modelDescription.xml"][:3000]}
            )
        ),
        names=("modelDescription.xml",),
    ),
    bad_fmu(
        "wrong-root-element",
        with_members(lambda content: content.update({"modelDescription.xml": b"<notAnFmu/>"})),
        names=("modelDescription.xml",),
    ),
    bad_fmu("fmi-1.0", with_xml(lambda root: root.set("fmiVersion", "1.0")), names=("1.0",)),
    bad_fmu("model-exchange-only", with_xml(model_exchange_only), names=("co-simulation",)),
    bad_fmu(
        "windows-only",
        with_members(lambda content: move_binaries(content, "win64", ".dll")),
        names=("no binary for this platform", LIBRARY, "win64"),
    ),
    bad_fmu(
        "no-binaries",
        with_members(lambda content: content.pop(LIBRARY)),
        names=("no binary for this platform", LIBRARY),
    ),
    bad_fmu(
        "other-model-identifier",
        with_xml(lambda root: root.find("CoSimulation").set("modelIdentifier", "other")),
        names=(f"binaries/{platform_folder('2.0')}/other.so",),
    ),
    bad_fmu("damaged-zip", corrupt_compressed_library, names=("damaged zip", LIBRARY)),
]

LIBRARIES = [
    bad_fmu(
        "truncated-library",
        with_library(lambda data: data[: len(data) // 2]),
        names=(LIBRARY, "truncated"),
    ),
    bad_fmu(
        "truncated-library-tail",
        with_library(lambda data: data[:-200]),
        names=(LIBRARY, "truncated"),
    ),
    bad_fmu("header-only-library", with_library(lambda data: data[:100]), names=("truncated",)),
    bad_fmu("empty-library", with_library(lambda data: b""), names=(LIBRARY, "empty")),
    bad_fmu(
        "garbage-library",
        with_library(lambda data: bytes(range(256)) * 200),
        names=(LIBRARY, "not an ELF"),
    ),
    bad_fmu(
        "aarch64-library", with_library(lambda data: patch(data, 18, "<H", 183)), names=("aarch64",)
    ),
    bad_fmu(
        "32-bit-library", with_library(lambda data: patch(data, 4, "<B", 1)), names=("32-bit",)
    ),
    bad_fmu(
        "executable-not-library",
        with_library(lambda data: patch(data, 16, "<H", 2)),
        names=("not a shared object",),
    ),
    bad_fmu(
        "zeroed-code",
        with_library(zero_text),
        child=True,
        names=("killed the child process with SIG",),
    ),
    bad_fmu(
        "missing-symbol",
        with_library(lambda data: data.replace(b"fmi2DoStep\0", b"fmi2DoStap\0")),
        child=True,
        names=(LIBRARY, "fmi2DoStep"),
    ),
    bad_fmu(
        "wrong-guid",
        with_xml(lambda root: root.set("guid", "{00000000-0000-0000-0000-000000000000}")),
        child=True,
        names=("instantiating it failed", "GUID"),
    ),
]

VARIABLES = [
    bad_fmu(
        "duplicated-output-reference",
        with_xml(lambda root: share_reference(root, "q[2]", "q[1]")),
        names=("q[1]", "q[2]", "value reference"),
    ),
    bad_fmu(
        "duplicated-input-output-reference",
        with_xml(lambda root: share_reference(root, "q[4]", "tau_m[4]")),
        names=("tau_m[4]", "q[4]", "value reference"),
    ),
    bad_fmu(
        "renamed-positions",
        with_xml(lambda root: rename_block(root, "q", "pos{j}")),
        names=("q[1]",),
    ),
    bad_fmu(
        "renamed-torques",
        with_xml(lambda root: rename_block(root, "tau_m", "torque{j}")),
        names=("tau_m[1..6]",),
    ),
    bad_fmu(
        "one-velocity-missing",
        with_xml(lambda root: drop_variable(root, "qd[6]")),
        names=("qd[6]",),
    ),
    bad_fmu(
        "output-as-local",
        with_xml(lambda root: variable(root, "q[3]").set("causality", "local")),
        names=("q[3]", "causality"),
    ),
    bad_fmu(
        "torque-in-radians",
        with_xml(lambda root: variable(root, "tau_m[5]").find("Real").set("unit", "rad")),
        names=("tau_m[5]", "unit 'rad'"),
    ),
]

MAPS = [
    bad_map("not-toml", "[variables\ntau_m = 1\n", "not valid TOML"),
    bad_map("not-utf8", b"[variables]\n\xff\xfe = 'x'\n", "not UTF-8"),
    bad_map("empty", "", "[variables]"),
    bad_map("unknown-table", '[variables]\n"q[1]" = "q[1]"\n[extra]\nx = 1\n', "'extra'"),
    bad_map("unknown-variable", '[variables]\ntorque = "x{j}"\n', "'torque'"),
    bad_map("not-a-string", '[variables]\n"q[1]" = 3\n', "'q[1]'", "3"),
    bad_map("empty-name", '[variables]\n"q[1]" = ""\n', "'q[1]'"),
    bad_map("nested-table", '[variables.q]\nj = "x"\n', "'q'"),
    bad_map("bad-index", '[variables]\n"tau_m[x]" = "y"\n', "'tau_m[x]'"),
    bad_map("index-zero", '[variables]\n"tau_m[0]" = "y"\n', "'tau_m[0]'", "from 1"),
    bad_map("template-without-axis", '[variables]\ntau_m = "drive.torque"\n', "'tau_m'", "{j}"),
    bad_map(
        "block-twice",
        '[variables]\ntau_m = "tau_m[{j}]"\n"tau_m[{j}]" = "tau_m[{j}]"\n',
        "tau_m",
        "twice",
    ),
    bad_map("template-names-absent", '[variables]\nqd = "joint{j}.speed"\n', "'joint1.speed'"),
    bad_map("entry-names-absent", '[variables]\n"q[1]" = "joint1.angle"\n', "'joint1.angle'"),
    bad_map(
        "optional-names-absent", '[variables]\n"tau_ext[2]" = "ext2"\n', "tau_ext[2]", "'ext2'"
    ),
    bad_map("beyond-the-axes", '[variables]\n"tau_m[7]" = "tau_m[1]"\n', "tau_m[7]", "6 axes"),
    bad_map("two-outputs-on-one", '[variables]\n"q[2]" = "q[1]"\n', "q[1]", "q[2]"),
    bad_map(
        "two-inputs-on-one", '[variables]\n"tau_ext[1]" = "tau_m[1]"\n', "tau_ext[1]", "tau_m[1]"
    ),
    bad_map("block-on-another", '[variables]\ntau_ext = "tau_m[{j}]"\n', "tau_ext[1]", "tau_m[1]"),
    Case(
        "map-template-short-of-one-axis",
        lambda fmu, folder: [
            "fmu",
            "check",
            str(
                with_xml(
                    lambda root: [rename(root, f"tau_ext[{j}]", f"ext{j}") for j in range(1, 6)]
                )(fmu, folder / "five.fmu")
            ),
            "--map",
            str(_file_in(folder, "short.toml", '[variables]\ntau_ext = "ext{j}"\n')),
        ],
        ("five.fmu", "short.toml", "'ext6'"),
    ),
    Case(
        "map-missing-file",
        lambda fmu, folder: ["fmu", "check", str(fmu), "--map", str(folder / "absent.toml")],
        ("absent.toml", "no such file"),
    ),
    Case(
        "map-directory",
        lambda fmu, folder: ["fmu", "check", str(fmu), "--map", str(_folder_in(folder, "m"))],
        ("is a directory",),
    ),
]

OUTPUTS = [
    bad_output("directory", lambda folder: _folder_in(folder, "out"), "out", "is a directory"),
    bad_output(
        "under-a-file",
        lambda folder: _file_in(folder, "plain.txt") / "tx40.fmu",
        "plain.txt",
        "is a file",
    ),
    bad_output("unwritable", lambda folder: Path("/proc/new.fmu"), "/proc/new.fmu", "cannot be"),
    bad_output("not an FMU", lambda folder: Path("/proc/version"), "/proc/version", "not an FMU"),
]

CATALOGUE = ARCHIVES + LIBRARIES + VARIABLES + MAPS + OUTPUTS


def run_cli(argv: list[str], capsys) -> tuple[int, str]:
    status = main(argv)
    return status, capsys.readouterr().err


def run_child(argv: list[str], scratch: Path) -> tuple[int, str]:
    """``python -m workbench ARGV`` in a child whose temporary folder is ``scratch``, required
    empty when the child ends: a broken FMU refused, even one that crashed the process probing
    it (:mod:`fmus.probe`), leaves no extracted files behind."""
    scratch.mkdir()
    env = os.environ | {
        "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        "TMPDIR": str(scratch),
    }
    done = subprocess.run(
        [sys.executable, "-m", "workbench", *argv],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        check=False,
    )
    assert list(scratch.iterdir()) == [], "the child left temporary files behind"
    return done.returncode, done.stderr


def test_the_catalogue_has_at_least_forty_cases():
    assert len(CATALOGUE) >= 40
    assert len({case.id for case in CATALOGUE}) == len(CATALOGUE)


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.child else []) for c in CATALOGUE],
)
def test_bad_input_is_one_typed_line(case, base, tmp_path, capsys):
    """Exit status 2 (a WorkbenchError), no traceback, one line naming the file and the
    variable or field. Reference: the CLI's contract (workbench.cli.main)."""
    argv = case.make(base, tmp_path)
    status, err = run_child(argv, tmp_path / "scratch") if case.child else run_cli(argv, capsys)
    assert status == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("workbench ")]
    assert len(lines) == 1 and lines[0].startswith(f"workbench {argv[0]}: error: "), err
    for name in case.names:
        assert name in lines[0], (name, lines[0])


def test_the_real_fmu_passes_the_check_that_loads_it(base, capsys):
    """The control of the catalogue: the unbroken FMU loads, instantiates and steps."""
    assert main(["fmu", "check", str(base)]) == 0
    assert capsys.readouterr().out.strip().endswith("usable as the plant")


def test_json_report_of_an_unusable_fmu_is_printed_before_the_error(base, tmp_path, capsys):
    """``fmu check --json`` still prints the report (usable false, the problem listed), then
    the one-line error with exit status 2."""
    import json

    bad = with_xml(lambda root: share_reference(root, "q[2]", "q[1]"))(base, tmp_path / "d.fmu")
    assert main(["fmu", "check", str(bad), "--json"]) == 2
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["usable"] is False and "q[2]" in report["problems"][0]
    assert captured.err.startswith("workbench fmu: error: FMU ") and "d.fmu" in captured.err


# --- the README's map examples ----------------------------------------------------------------


def readme_map_lines() -> list[str]:
    """The map entries of the README's paragraph on the map format, as written there."""
    text = (ROOT / "README.md").read_text()
    paragraph = text[text.index("An external FMU with other variable names") :].split("\n\n")[0]
    return [span for span in re.findall(r"`([^`]+)`", paragraph) if " = " in span]


def apply_readme_line(root: ET.Element, line: str) -> None:
    """Rename the FMU's variables the way the README's map entry ``line`` says they are named."""
    ours, theirs = (part.strip().strip('"') for part in line.split(" = "))
    block = ours.split("[")[0]
    if "{j}" in theirs:
        rename_block(root, block, theirs)
    else:
        rename(root, ours, theirs)


def test_readme_map_examples_are_those_of_the_format():
    lines = readme_map_lines()
    assert '"tau_m[{j}]" = "drive{j}.torque"' in lines  # per element
    assert any(re.fullmatch(r'\w+ = "[^"]*\{j\}[^"]*"', line) for line in lines)  # per block
    assert any(re.fullmatch(r'"\w+\[\d+\]" = "[^"]+"', line) for line in lines)  # one variable


def test_readme_map_examples_drive_the_renamed_fmu(base, gains, tmp_path, capsys):
    """An FMU renamed as the README's map entries say, checked and driven with a map made of
    exactly those entries. Reference: the same closed loop on the unrenamed FMU, bit-identical
    (same binary, same value references)."""
    lines = readme_map_lines()
    renamed = with_xml(lambda root: [apply_readme_line(root, line) for line in lines])(
        base, tmp_path / "renamed.fmu"
    )
    path = tmp_path / "map.toml"
    path.write_text("[variables]\n" + "\n".join(lines) + "\n")
    mapping = read_variable_map(path)
    report = check_fmu(renamed, mapping=mapping, load=False)
    names = {ours: theirs for ours, theirs, _, _ in report.provided}
    assert report.usable and report.n_axes == 6, report.problems
    assert names["tau_m[6]"] == "drive6.torque" and names["q[1]"] == "joint1.angle"
    assert main(["fmu", "check", str(renamed), "--map", str(path)]) == 0
    assert "drive1.torque … drive6.torque" in capsys.readouterr().out
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains,
        duration=0.2,
    )
    expected = simulate_closed_loop(base, config).to_frame()
    swapped = simulate_closed_loop(renamed, config, mapping=mapping).to_frame()
    assert_frame_equal(swapped, expected, check_exact=True)


def test_the_map_knows_every_block_of_the_plant_interface():
    from fmus.variable_map import BLOCK_NAMES
    from fmus.variables import BLOCKS

    assert tuple(BLOCKS) == BLOCK_NAMES


def test_per_block_and_per_element_templates_are_the_same_map(tmp_path):
    (tmp_path / "block.toml").write_text('[variables]\nqd = "joint{j}.speed"\n')
    (tmp_path / "element.toml").write_text('[variables]\n"qd[{j}]" = "joint{j}.speed"\n')
    block, element = (read_variable_map(tmp_path / f"{n}.toml") for n in ("block", "element"))
    assert [block.their_name(f"qd[{j}]") for j in (1, 6)] == ["joint1.speed", "joint6.speed"]
    assert block.templates == element.templates == {"qd": "joint{j}.speed"}


# --- the compile cache --------------------------------------------------------------------


def cached_plant(cache: Path) -> Path:
    (fmu,) = (cache / "fmus").glob("tx40_rigid_plant-*.fmu")
    return fmu


@pytest.mark.parametrize(
    "damage",
    ["truncate-archive", "truncate-library-inside", "drop-record"],
)
def test_a_damaged_cached_fmu_is_rebuilt(gains, tmp_path, monkeypatch, damage):
    """Reference: the FMU built into an empty cache. The damaged cached file is detected by
    its recorded size and SHA-256, rebuilt, and the rebuilt FMU checks and runs."""
    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path / "cache"))
    robot = load_robot("tx40")
    first = build_plant_fmu(robot)
    intact = first.read_bytes()
    if damage == "truncate-archive":
        first.write_bytes(intact[: len(intact) // 3])
    elif damage == "truncate-library-inside":
        content = members(first)
        content[LIBRARY] = content[LIBRARY][: len(content[LIBRARY]) // 2]
        write_zip(first, content)
    else:
        first.with_name(first.name + INTEGRITY_SUFFIX).unlink()
    assert first.read_bytes() != intact or damage == "drop-record"
    again = build_plant_fmu(robot)
    assert again == first == cached_plant(tmp_path / "cache")
    assert members(again)[LIBRARY] == members_library(intact, tmp_path)
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains,
        duration=0.1,
    )
    assert np.all(np.isfinite(simulate_closed_loop(again, config).q))


def test_a_truncated_cached_stepper_library_is_rebuilt(base, gains, tmp_path, monkeypatch):
    """The driver's compiled stepper, cached by the toolchain: truncated in the cache, it is
    detected by its recorded size and SHA-256 before loading (loading it would kill the process
    with SIGBUS), rebuilt, and drives the FMU. Reference: the closed loop through ctypes calls
    (its controller then in numpy, :mod:`workbench.simulation.native_loop` needing the stepper),
    to rounding: 1e-12 relative."""
    from fmus import native_step
    from identification.toolchain import build_library, c_compiler

    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path / "cache"))
    path = build_library(
        native_step.SOURCE, label="fmu_stepper", compiler=c_compiler(), flags=native_step.FLAGS
    )
    path.write_bytes(path.read_bytes()[:5000])
    monkeypatch.setattr(native_step, "_LIBRARY", None)
    assert native_step.stepper_function() is not None
    assert cache_problem(path) is None
    assert shared_library_problem(path.read_bytes()) is None
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains,
        duration=0.1,
    )
    native = simulate_closed_loop(base, config).to_frame()
    monkeypatch.setattr("fmus.fmi_calls.stepper_function", lambda: None)
    through_ctypes = simulate_closed_loop(base, config).to_frame()
    assert_frame_equal(native, through_ctypes, check_exact=False, rtol=1e-12, atol=1e-12)


def members_library(archive: bytes, folder: Path) -> bytes:
    (folder / "intact.fmu").write_bytes(archive)
    return members(folder / "intact.fmu")[LIBRARY]


# --- a study on an external FMU -------------------------------------------------------------

STUDY = """
[study]
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 3.5
monte_carlo_draws = 20
observer_gains = []
{plant}
[study.collision]
first = 0.5
spacing = 0.5
duration = 0.3
"""


def study_case(name: str, plant: Callable[[Path, Path], str], names: tuple[str, ...]):
    return pytest.param(plant, names, id=name)


def _study_plant(maker):
    def plant(fmu: Path, folder: Path) -> str:
        return f'fmu = "{maker(fmu, folder / "plant.fmu")}"'

    return plant


def _aliasing(fmu: Path, folder: Path) -> str:
    (folder / "alias.toml").write_text('[variables]\n"q[2]" = "q[1]"\n')
    return f'fmu = "{fmu}"\nmap = "{folder / "alias.toml"}"'


@pytest.mark.slow
@pytest.mark.parametrize(
    ("plant", "names"),
    [
        study_case(
            "truncated-library",
            _study_plant(with_library(lambda data: data[: len(data) // 2])),
            ("plant.fmu", "truncated"),
        ),
        study_case(
            "crashing-library",
            _study_plant(with_library(zero_text)),
            ("plant.fmu", "killed the child process with SIG"),
        ),
        study_case("aliasing-map", _aliasing, ("alias.toml", "q[1]", "q[2]")),
        study_case(
            "map-without-fmu",
            lambda fmu, folder: 'map = "some.toml"',
            ("some.toml", "without study.fmu"),
        ),
    ],
)
def test_study_refuses_a_broken_external_plant(plant, names, base, tmp_path):
    """The study (a child ``python -m workbench run``) refuses the plant before driving it:
    exit status 2, no traceback, the file and the variable named; never a dead process."""
    config = tmp_path / "study.toml"
    config.write_text(STUDY.format(plant=plant(base, tmp_path)))
    status, err = run_child(
        ["run", str(config), "--out", str(tmp_path / "out"), "--quiet"], tmp_path / "scratch"
    )
    assert status == 2, err
    assert "Traceback" not in err
    for name in names:
        assert name in err, (name, err)


DIVERGING = """
[study]
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 3.0
monte_carlo_draws = 20
observer_gains = []
fmu = "{fmu}"
[study.collision]
first = 0.3
spacing = 0.5
duration = 0.1
amplitude = 1e300
"""


@pytest.mark.slow
def test_study_step_failing_halfway_names_the_fmu_time_and_values(base, tmp_path):
    """The real FMU as an external plant, hit by a collision torque of 1e300 N·m that
    overflows its state: its fmi2DoStep returns Discard inside the collision (0.3 s ≤ t <
    0.4 s). The study stops with one line naming the FMU, the call, the time and the values
    of the variables at that step (the 1e+300 external torque among them)."""
    config = tmp_path / "study.toml"
    config.write_text(DIVERGING.format(fmu=base))
    status, err = run_child(
        ["run", str(config), "--out", str(tmp_path / "out"), "--quiet"], tmp_path / "scratch"
    )
    assert status == 2, err
    assert "Traceback" not in err
    line = next(line for line in err.splitlines() if line.startswith("workbench run: error"))
    match = re.search(r"tx40\.fmu: fmi2DoStep returned Discard at t = ([\d.]+) s", line)
    assert match and 0.3 <= float(match.group(1)) < 0.4, line
    assert re.search(r"tau_ext = \[[^\]]*1e\+300[^\]]*\].*q = \[[-\d.e+, ]+\]", line), line
