"""The plant FMU: FMI validation, open-loop equivalence with the dynamic model, state get/set,
loading from a plain C program, the build cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from numpy.testing import assert_allclose, assert_array_equal

from fmus import simulate_open_loop
from fmus.build import build_plant_fmu, plant_sources, platform_folder
from fmus.driver import FMUDriver
from identification import DynamicModel, load_robot

Q0 = np.array([0.1, -0.4, 0.6, 0.2, -0.3, 0.5])
TS = 1e-3


@pytest.fixture(scope="session")
def plant_fmus():
    """The rigid and elastic tx40 plants, built once into a test cache."""
    return {
        "rigid": build_plant_fmu(load_robot("tx40")),
        "elastic": build_plant_fmu(load_robot("tx40-elastic"), elastic=True),
    }


def torque_sequence(n_steps: int, n: int) -> np.ndarray:
    """Seeded smooth-ish torques (N·m) that move every axis."""
    rng = np.random.default_rng(4)
    return 5.0 * np.sin(np.outer(np.arange(n_steps) * TS, rng.uniform(2, 9, n))) + rng.normal(
        0.0, 1.0, (n_steps, n)
    )


SLIDING_OFFSET = np.array([25.0, 60.0, 25.0, 25.0, 25.0, 25.0])
"""N·m added to the torques of the equivalence tests: beyond every axis's F_s + |G| + noise and
the reaction of the other axes (axis 2 of the rigid tx40 stays stuck under 25 N·m while axis 3
accelerates), so that each axis breaks away in step 0 and keeps sliding one way. The plant
sticks and stops (stick-slip Coulomb friction, :mod:`fmus.wrapper_source`); the model's
F_s sign(q̇) is the plant only while every axis slides, so the equivalence is checked from a
row where all slide."""


def assert_all_sliding(velocities):
    """Precondition of an equivalence window: no velocity is zero or changes sign in it."""
    signs = np.sign(velocities)
    assert np.all(signs != 0) and np.all(signs == signs[0])


def rk4(f, x, h):
    """One classical Runge–Kutta step of x' = f(x)."""
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def run_fmu(path, tau_m, *, tau_ext=None, elastic=False):
    n_steps, n = tau_m.shape
    with FMUDriver(path, n_steps=n_steps, ts=TS, start_values=start_values()) as driver:
        driver.inputs[:, :n] = tau_m
        if tau_ext is not None:
            driver.inputs[:, n:] = tau_ext
        for k in range(n_steps):
            driver.step(k)
        return driver.outputs.copy(), driver


def start_values():
    return {f"q0[{j + 1}]": value for j, value in enumerate(Q0)}


@pytest.mark.parametrize("kind", ["rigid", "elastic"])
def test_fmu_passes_fmpy_validation(plant_fmus, kind):
    assert validate_fmu(str(plant_fmus[kind])) == []


def test_rigid_open_loop_equals_forward_dynamics_with_rk4(plant_fmus):
    """Reference: DynamicModel.forward_dynamics (numpy LU solve) integrated by the same RK4 in
    Python, inputs held over each step. Tolerance 1e-9 relative over 149 steps: rounding only
    (Cholesky vs LU, X- vs χ-substituted expressions differ by ~1e-15 per evaluation).
    Since the plant sticks, the torques carry SLIDING_OFFSET and the comparison starts at row 1,
    from the plant's state there (in step 0 the plant breaks away with friction +F_s from the
    first stage, the model's sign(0) = 0 gives none)."""
    model = DynamicModel(load_robot("tx40"), evaluation="mapped")
    tau = torque_sequence(150, 6) + SLIDING_OFFSET
    outputs, _ = run_fmu(plant_fmus["rigid"], tau)
    assert_all_sliding(outputs[1:, 6:12])
    x = outputs[1, :12].copy()
    expected = [x]
    for u in tau[1:]:
        x = rk4(
            lambda s, u=u: np.concatenate([s[6:], model.forward_dynamics(s[:6], s[6:], u)]), x, TS
        )
        expected.append(x)
    expected = np.array(expected)
    assert_allclose(outputs[1:, :12], expected, rtol=1e-9, atol=1e-12)
    assert np.ptp(expected[:, :6], axis=0).min() > 1e-4  # every axis moves


def test_elastic_open_loop_equals_forward_dynamics_with_rk4(plant_fmus):
    """Reference: the elastic model (2)–(3) of DynamicModel (link_torque, motor_torque, M),
    RK4 with the FMU's 8 substeps. Tolerance 1e-8 relative over 50 steps: rounding only.
    Since the plant sticks (axis 2 goes through stick-slip until row ~45), the motor torques
    carry SLIDING_OFFSET and the comparison starts at row 50 from the plant's state there, where
    every joint and motor slides one way; the static equilibrium θ0 = q0 + K⁻¹G(q0) is checked
    on row 0."""
    model = DynamicModel(load_robot("tx40-elastic"), elastic=True, evaluation="mapped")
    tau_m = torque_sequence(100, 6) + SLIDING_OFFSET
    tau_ext = 0.5 * torque_sequence(100, 6)[::-1]
    outputs, driver = run_fmu(plant_fmus["elastic"], tau_m, tau_ext=tau_ext, elastic=True)
    start = 50
    stiffness = np.array([1e5, 1e5, 5e4, 1.5e4, 1.5e4, 6e3])
    theta0 = Q0 + model.link_torque(Q0, np.zeros(6), np.zeros(6), Q0) / stiffness

    inertia = np.array([joint.Ia for joint in model.robot.joints])
    zeros = np.zeros(6)

    def f(s, tm, te):
        # q̈ = M⁻¹(τ_ext − h_link) of (2), θ̈ = J⁻¹(τ_m − h_motor) of (3), from link_torque and
        # motor_torque at zero accelerations (forward_dynamics_elastic divides by a J of the
        # wrong shape: DynamicModel.drive_constants returns only J_1).
        q, qd, th, thd = np.split(s, 4)
        h_link = model.link_torque(q, qd, zeros, th)
        qdd = np.linalg.solve(model.mass_matrix(q), te - h_link)
        thdd = (tm - model.motor_torque(q, th, thd, zeros)) / inertia
        return np.concatenate([qd, qdd, thd, thdd])

    q, qd, th, thd = (driver.columns(b) for b in ("q", "qd", "theta", "thetad"))
    got = np.hstack([outputs[:, q], outputs[:, qd], outputs[:, th], outputs[:, thd]])
    assert_allclose(got[0, 12:18], theta0, rtol=1e-12)
    assert_all_sliding(np.hstack([got[start:, 6:12], got[start:, 18:]]))
    x = got[start].copy()
    expected = [x]
    for tm, te in zip(tau_m[start:], tau_ext[start:], strict=True):
        for _ in range(8):
            x = rk4(lambda s, tm=tm, te=te: f(s, tm, te), x, TS / 8)
        expected.append(x)
    expected = np.array(expected)
    assert_allclose(got[start:], expected, rtol=1e-8, atol=1e-11)


def test_qdd_output_is_the_acceleration_of_the_applied_torque(plant_fmus):
    """Direct feedthrough: qdd[k] = q̈(q_k, q̇_k, τ_k), checked against inverse dynamics
    τ = M q̈ + C q̇ + G + τ_f of (1) to 1e-9 N·m (rounding of a 6×6 solve), on the rows where
    every axis slides (torques with SLIDING_OFFSET, rows 1…49; on row 0 the plant is at rest and
    breaks away, where τ_f = F_s sign(0) = 0 of the model is not the plant's friction)."""
    model = DynamicModel(load_robot("tx40"), evaluation="mapped")
    tau = torque_sequence(50, 6) + SLIDING_OFFSET
    outputs, _ = run_fmu(plant_fmus["rigid"], tau)
    rows = slice(1, 50)
    assert_all_sliding(outputs[rows, 6:12])
    torque = model.inverse_dynamics(outputs[rows, :6], outputs[rows, 6:12], outputs[rows, 12:18])
    assert_allclose(torque, tau[rows], atol=1e-9)


def test_state_get_and_set_replays_a_trajectory_exactly(plant_fmus):
    """Reference: the same run without restoring; bit-identical (same code, same inputs)."""
    tau = torque_sequence(200, 6)
    with FMUDriver(plant_fmus["rigid"], n_steps=200, start_values=start_values()) as driver:
        driver.inputs[:, :6] = tau
        for k in range(100):
            driver.step(k)
        state = driver.get_state()
        for k in range(100, 200):
            driver.step(k)
        first = driver.outputs[101:].copy()
        driver.set_state(state)
        driver.free_state(state)
        for k in range(100, 200):
            driver.step(k)
        assert_array_equal(driver.outputs[101:], first)


def test_build_is_cached_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("IMPACT_WORKBENCH_CACHE", str(tmp_path / "cache"))
    robot = load_robot("tx40")
    first = build_plant_fmu(robot, output=tmp_path / "a.fmu")
    assert first == tmp_path / "a.fmu" and zipfile.is_zipfile(first)
    cached = list((tmp_path / "cache" / "fmus").glob("*.fmu"))
    assert len(cached) == 1
    build_plant_fmu(robot)
    assert list((tmp_path / "cache" / "fmus").glob("*.fmu")) == cached
    other = plant_sources(robot, substeps=2)
    assert other.digest != plant_sources(robot).digest
    assert other.model_description != plant_sources(robot).model_description


def test_changed_robot_changes_the_digest(tmp_path):
    robot = load_robot("tx40")
    text = robot.source.read_text().replace("Fv = 7.9379", "Fv = 7.9380", 1)
    changed = tmp_path / "tx40-changed.toml"
    changed.write_text(text.replace('name = "tx40"', 'name = "tx40"', 1))
    assert plant_sources(load_robot(changed)).digest != plant_sources(robot).digest


C_PROGRAM = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
typedef struct {
  void (*logger)(void*, const char*, int, const char*, const char*, ...);
  void* (*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void*);
  void (*stepFinished)(void*, int);
  void* componentEnvironment;
} Callbacks;
static void logger(void* env, const char* name, int status, const char* cat, const char* f, ...) {
  va_list args; va_start(args, f); vfprintf(stderr, f, args); va_end(args);
  (void)env; (void)name; (void)status; (void)cat;
}
typedef void* (*Instantiate)(const char*, int, const char*, const char*, const Callbacks*, int,
                             int);
typedef int (*Setup)(void*, int, double, double, int, double);
typedef int (*Mode)(void*);
typedef int (*Access)(void*, const unsigned int*, size_t, double*);
typedef int (*Step)(void*, double, double, int);
int main(int argc, char** argv) {
  Callbacks callbacks = {logger, calloc, free, NULL, NULL};
  void* lib = dlopen(argv[1], RTLD_NOW);
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  Instantiate instantiate = (Instantiate)dlsym(lib, "fmi2Instantiate");
  Setup setup = (Setup)dlsym(lib, "fmi2SetupExperiment");
  Mode enter = (Mode)dlsym(lib, "fmi2EnterInitializationMode");
  Mode leave = (Mode)dlsym(lib, "fmi2ExitInitializationMode");
  Access set = (Access)dlsym(lib, "fmi2SetReal"), get = (Access)dlsym(lib, "fmi2GetReal");
  Step step = (Step)dlsym(lib, "fmi2DoStep");
  void* c = instantiate("plant", 1, argv[2], "", &callbacks, 0, 0);
  if (!c) return 2;
  unsigned int q0_2 = 31, tau_m[6] = {0, 1, 2, 3, 4, 5}, q[6] = {12, 13, 14, 15, 16, 17};
  double start = -0.4, torque[6] = {1, -2, 3, -1, 0.5, 0.2}, values[6];
  if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || set(c, &q0_2, 1, &start) || leave(c)) return 3;
  for (int k = 0; k < 500; ++k)
    if (set(c, tau_m, 6, torque) || step(c, k * 1e-3, 1e-3, 1)) return 4;
  if (get(c, q, 6, values)) return 5;
  for (int j = 0; j < 6; ++j) printf("%.17g\n", values[j]);
  return 0;
}
"""


@pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None, reason="needs a C compiler"
)
def test_fmu_steps_from_a_plain_c_program_through_dlopen(plant_fmus, tmp_path):
    """Reference: the same FMU stepped from Python; identical numbers (same binary)."""
    path = plant_fmus["rigid"]
    with zipfile.ZipFile(path) as archive:
        archive.extractall(tmp_path / "fmu")
        xml = archive.read("modelDescription.xml").decode()
    guid = xml.split('guid="')[1].split('"')[0]
    library = next((tmp_path / "fmu" / "binaries" / platform_folder("2.0")).glob("*.so"))
    (tmp_path / "main.c").write_text(C_PROGRAM)
    compiler = os.environ.get("CC") or shutil.which("cc") or "gcc"
    subprocess.run(
        [compiler, "-std=c99", str(tmp_path / "main.c"), "-o", str(tmp_path / "main"), "-ldl"],
        check=True,
    )
    done = subprocess.run(
        [str(tmp_path / "main"), str(library), guid],
        capture_output=True,
        text=True,
        check=True,
        env={},
    )
    from_c = np.array([float(line) for line in done.stdout.split()])
    torque = np.tile([1, -2, 3, -1, 0.5, 0.2], (500, 1))
    with FMUDriver(path, n_steps=500, start_values={"q0[2]": -0.4}) as driver:
        driver.inputs[:, :6] = torque
        for k in range(500):
            driver.step(k)
        assert_array_equal(from_c, driver.outputs[500, :6])


def test_ctypes_path_steps_exactly_like_the_compiled_stepper(plant_fmus, monkeypatch):
    """The driver without a C compiler (four ctypes calls per step) against the compiled
    one-call stepper: the same FMU calls in the same order, so bit-identical outputs."""
    tau = torque_sequence(100, 6)
    native, _ = run_fmu(plant_fmus["rigid"], tau)
    monkeypatch.setattr("fmus.fmi_calls.stepper_function", lambda: None)
    through_ctypes, driver = run_fmu(plant_fmus["rigid"], tau)
    assert driver._native is None
    assert_array_equal(through_ctypes, native)


def test_open_loop_peer_agrees_with_the_driver(plant_fmus):
    """fmpy's own master (:func:`fmus.simulate_open_loop`) against the driver, a constant torque
    beyond friction from rest at q = 0 (zero torque would leave the sticking plant at rest);
    reference: the driver's run. fmpy steps by t_k+1 − t_k, which differs from ts by rounding,
    so the two agree to rounding only: tolerance 1e-12 rad over 0.2 s."""
    n_steps = 200
    torque = np.array([9.0, -9.0, 8.0, 3.0, -4.0, 2.5])  # N·m, beyond each F_s + |G(0)|
    records = simulate_open_loop(
        plant_fmus["rigid"],
        stop_time=n_steps * TS,
        ts=TS,
        output_interval=TS,
        start_values={f"tau_m[{j + 1}]": value for j, value in enumerate(torque)},
    )
    with FMUDriver(plant_fmus["rigid"], n_steps=n_steps, ts=TS) as driver:
        driver.inputs[:, :6] = torque
        for k in range(n_steps):
            driver.step(k)
        q = driver.outputs[:, driver.columns("q")]
    assert_allclose(records["time"], np.arange(n_steps + 1) * TS, rtol=0, atol=1e-15)
    peer = np.column_stack([records[f"q[{j}]"] for j in range(1, 7)])
    assert np.abs(q[-1]).min() > 1e-3  # every axis moves: the comparison is not trivial
    assert_allclose(peer, q, rtol=0, atol=1e-12)


def test_serialized_state_replays_exactly(plant_fmus):
    """fmi2SerializeFMUstate / fmi2DeSerializeFMUstate round trip; reference: the first pass."""
    tau = torque_sequence(60, 6)
    with FMUDriver(plant_fmus["elastic"], n_steps=60, start_values=start_values()) as driver:
        driver.inputs[:, :6] = tau
        for k in range(30):
            driver.step(k)
        fmu = driver._fmu
        state = driver.get_state()
        serialized = fmu.serializeFMUstate(state)
        driver.free_state(state)
        for k in range(30, 60):
            driver.step(k)
        first = driver.outputs[31:].copy()
        restored = fmu.deSerializeFMUstate(serialized)
        driver.set_state(restored)
        driver.free_state(restored)
        for k in range(30, 60):
            driver.step(k)
        assert_array_equal(driver.outputs[31:], first)


def test_missing_compiler_gives_one_clear_error(tmp_path, monkeypatch, capsys):
    from workbench.cli import main

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    assert main(["fmu", "build", "tx40", "-o", str(tmp_path / "x.fmu")]) == 2
    message = capsys.readouterr().err
    assert "no C compiler found" in message and "apt-get install gcc" in message
