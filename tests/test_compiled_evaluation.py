"""Compiled batch evaluation: same numbers as CasADi's own evaluation, cached by content, and
clear errors for bad shapes."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from filters.errors import ConfigError, DimensionError, ModelKindError
from identification import DynamicModel, load_robot
from identification.compiled import CompiledLibrary, MappedFunctions, evaluation_threads, one_thread
from tests.helpers import random_states


def test_compiled_and_mapped_evaluations_agree(tx40_model):
    """Generated C versus CasADi's virtual machine on the same expressions: rounding only
    (both evaluate the same operation sequence; measured 0, tolerance 1e-13 relative)."""
    mapped = DynamicModel(tx40_model.robot, evaluation="mapped")
    q, qd, qdd = random_states(tx40_model.robot, 25, seed=50)
    for name, args in [
        ("regressor", (q, qd, qdd)),
        ("mass_matrix", (q,)),
        ("coriolis_matrix", (q, qd)),
        ("inverse_dynamics", (q, qd, qdd)),
    ]:
        ours, theirs = getattr(tx40_model, name)(*args), getattr(mapped, name)(*args)
        np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13 * np.max(np.abs(theirs)))


def test_both_evaluators_return_samples_by_rows(elastic_model):
    """Every function, compiled and mapped, gives (N, size) in the same layout: bit-for-bit the
    same operations, so equal to 1e-13."""
    mapped = DynamicModel(elastic_model.robot, elastic=True, evaluation="mapped")
    for name, function in elastic_model.functions.items():
        inputs = [
            np.random.default_rng(i).normal(size=(3, function.numel_in(i)))
            for i in range(function.n_in())
        ]
        ours = elastic_model._evaluator(name).evaluate(name, inputs, 3)
        theirs = mapped._evaluator(name).evaluate(name, inputs, 3)
        for a, b in zip(ours, theirs, strict=True):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(b).max()))
    np.testing.assert_array_equal(mapped.drive_constants()[0], elastic_model.drive_constants()[0])
    assert mapped.drive_constants()[0].shape == (6,)


def test_a_changed_robot_never_reuses_a_stale_library():
    """Geometry is compiled into the code, so a changed placement gives another library; the
    parameters are inputs of the compiled functions, so a changed mass needs no rebuild."""
    model = DynamicModel(load_robot("tx40"))
    path = model._evaluator("mass_matrix").library_path()
    longer = load_robot("tx40")
    longer.joints[2].translation[0] += 0.1  # a longer upper arm
    changed = DynamicModel(longer)
    assert changed._evaluator("mass_matrix").library_path() != path
    q = np.full(6, 0.3)
    assert not np.allclose(model.mass_matrix(q), changed.mass_matrix(q))
    heavier = load_robot("tx40")
    heavier.joints[2].inertial[9] += 1.0
    heavier_model = DynamicModel(heavier)
    assert heavier_model._evaluator("mass_matrix").library_path() == path
    assert not np.allclose(model.mass_matrix(q), heavier_model.mass_matrix(q))


def test_libraries_are_built_on_first_use_and_then_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path))
    model = DynamicModel(load_robot("tx40"))
    assert list(tmp_path.iterdir()) == []  # constructing builds nothing
    model.gravity(np.zeros(6))
    built = sorted(p.name for p in tmp_path.iterdir())
    # the library, its integrity record (size and SHA-256) and its build lock (toolchain)
    assert len(built) == 3 and built[0].endswith(".so")
    assert built[1:] == [built[0] + ".lock", built[0] + ".sha256"]
    DynamicModel(load_robot("tx40")).gravity(np.ones(6))
    assert sorted(p.name for p in tmp_path.iterdir()) == built


def test_importing_the_packages_builds_nothing(tmp_path):
    env = {"IMPACT_WORKBENCH_CACHE": str(tmp_path), "PATH": ""}
    code = "import identification, filters, fmus, reports, workbench, workbench.cli"
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    assert list(tmp_path.iterdir()) == []


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    from filters.errors import ToolchainError

    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path))
    model = DynamicModel(load_robot("tx40"))
    library = CompiledLibrary([model.functions["gravity"]], label="x", compiler="no-such-cc")
    with pytest.raises(ToolchainError, match="no-such-cc"):
        library.build()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda m: m.mass_matrix(np.zeros(5)), r"q has shape \(1, 5\)"),
        (
            lambda m: m.inverse_dynamics(np.zeros((4, 6)), np.zeros((3, 6)), np.zeros((4, 6))),
            "different sample counts",
        ),
        (lambda m: m.gravity(np.zeros(6), params=np.ones(3)), "52 base parameters"),
        (lambda m: m.regressor(np.zeros(6), np.zeros(6)), "takes 3 state arrays"),
    ],
)
def test_bad_shapes_raise_dimension_errors(tx40_model, call, message):
    with pytest.raises(DimensionError, match=message):
        call(tx40_model)


@pytest.mark.parametrize("count", [1, 3], ids=["too few", "too many"])
def test_inputs_not_one_per_function_input_are_refused(tx40_model, count):
    """Reference: the gravity function's two inputs (q, χ): one array or three are refused by
    name, compiled and mapped, before any is read (a missing one would be read past its end)."""
    function = tx40_model.functions["gravity"]
    inputs = [np.zeros(6), tx40_model.base_values, np.zeros(6)][:count]
    for evaluator in (
        CompiledLibrary([function], label="gravity_only"),
        MappedFunctions([function]),
    ):
        with pytest.raises(DimensionError, match=rf"gravity: {count} input arrays, expected 2"):
            evaluator.evaluate("gravity", inputs, 1)


def test_elastic_only_methods_refuse_the_rigid_model(tx40_model, elastic_model):
    with pytest.raises(ModelKindError, match="elastic model"):
        tx40_model.link_torque(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6))
    with pytest.raises(ModelKindError, match="link_torque"):
        elastic_model.inverse_dynamics(np.zeros(6), np.zeros(6), np.zeros(6))


def test_the_compiler_version_is_part_of_the_cache_key():
    """Two compilers of the same command name but other versions must not share a library:
    the key holds the first line of ``--version`` (here of the system compiler)."""
    from identification.toolchain import c_compiler, compiler_identity

    compiler = c_compiler()
    identity = compiler_identity(compiler)
    assert identity.startswith(compiler) and len(identity) > len(compiler)
    assert compiler_identity("no-such-cc") == "no-such-cc"


def test_a_damaged_cached_library_is_rebuilt_before_loading(tmp_path, monkeypatch):
    """A cached shared library truncated, altered or without its record is rebuilt, not loaded
    (loading a truncated one kills the process with SIGBUS). Reference: the function's value."""
    import ctypes

    from identification.toolchain import INTEGRITY_SUFFIX, build_library, cache_problem

    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path / "cache"))
    source = "double twice(double x) { return 2.0 * x; }\n"
    path = build_library(source, label="twice")
    assert cache_problem(path) is None
    intact = path.read_bytes()
    damages = {
        "truncated": lambda: path.write_bytes(intact[:3000]),
        "altered": lambda: path.write_bytes(intact[:-1] + bytes([intact[-1] ^ 0xFF])),
        "no record": lambda: path.with_name(path.name + INTEGRITY_SUFFIX).unlink(),
    }
    for damage, apply in damages.items():
        apply()
        assert cache_problem(path) is not None, damage
        assert build_library(source, label="twice") == path
        assert cache_problem(path) is None, damage
    # Loaded once, at the end: writing over a loaded library in place would fault this process.
    twice = ctypes.CDLL(str(path)).twice
    twice.restype, twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert twice(1.5) == 3.0


def test_concurrent_builds_of_one_library_compile_it_once(tmp_path):
    """Two processes asking for the same library at once (a campaign's workers, a parallel test
    run): one compiles, the other waits on the cache's lock and loads the result. Reference: a
    compiler wrapper that logs each call and takes 1 s, so that the two requests overlap."""
    log = tmp_path / "compiler-calls"
    wrapper = tmp_path / "slow-cc"
    wrapper.write_text(  # its --version (the cache key) is not a compilation
        f'#!/bin/sh\n[ "$1" = --version ] || {{ echo call >> "{log}"; sleep 1; }}\nexec cc "$@"\n'
    )
    wrapper.chmod(0o755)
    code = (
        "from identification.toolchain import build_library\n"
        "print(build_library('double three(void) { return 3.0; }', label='three',"
        f" compiler='{wrapper}'))"
    )
    env = {**os.environ, "IMPACT_WORKBENCH_CACHE": str(tmp_path / "cache")}
    children = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    paths = {child.communicate(timeout=60)[0].strip() for child in children}
    assert all(child.returncode == 0 for child in children)
    assert len(paths) == 1 and log.read_text().splitlines() == ["call"]


def test_a_robot_model_is_built_once_per_process_and_rebuilt_when_the_robot_changes():
    """The symbolic model, base parameters and CasADi functions of a robot are kept: a second
    model of the same robot content shares them; a robot with one friction value changed
    (Fv of axis 1, which the base parameters carry) gets its own."""
    import dataclasses

    first, second = DynamicModel(load_robot("puma560")), DynamicModel(load_robot("puma560"))
    assert second.functions is first.functions and second.base is first.base
    assert not first.base.regrouping.flags.writeable
    robot = load_robot("puma560")
    joints = (dataclasses.replace(robot.joints[0], Fv=robot.joints[0].Fv + 1.0), *robot.joints[1:])
    changed = DynamicModel(dataclasses.replace(robot, joints=joints))
    assert changed.functions is not first.functions
    assert changed.base_values[list(changed.base_names).index("Fv1")] == robot.joints[0].Fv + 1.0


@pytest.mark.parametrize("threads", ["1", "3"])
def test_the_thread_count_does_not_change_a_number(tx40_model, monkeypatch, threads):
    """A batch call split over threads evaluates each sample alone by the same code: its outputs
    equal a one-thread call's bit for bit (tolerance none), with spans that do not divide N."""
    q, qd, qdd = random_states(tx40_model.robot, 3 * 1024 + 7, seed=51)
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "1")
    reference = [tx40_model.regressor(q, qd, qdd), tx40_model.coriolis_matrix(q, qd)]
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", threads)
    assert evaluation_threads() == int(threads)
    split = [tx40_model.regressor(q, qd, qdd), tx40_model.coriolis_matrix(q, qd)]
    for ours, theirs in zip(split, reference, strict=True):
        np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("value", ["0", "two", "-1"])
def test_a_bad_thread_count_is_refused_by_name(monkeypatch, value):
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", value)
    with pytest.raises(ConfigError, match=rf"IMPACT_WORKBENCH_THREADS = '{value}'"):
        evaluation_threads()


def test_one_thread_holds_while_any_user_is_inside(monkeypatch):
    """A campaign run's context: 1 thread however many the variable asks, until the last user
    leaves it."""
    monkeypatch.setenv("IMPACT_WORKBENCH_THREADS", "3")
    with one_thread():
        with one_thread():
            assert evaluation_threads() == 1
        assert evaluation_threads() == 1
    assert evaluation_threads() == 3
