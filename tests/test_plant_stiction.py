"""The plant's stick-slip Coulomb friction (:mod:`fmus.wrapper_source`): rest, breakaway, stop
and restart, convergence in the substeps, energy decay.

References: a real arm at rest under |G| < F_s does not move (exact zeros are asked: a stuck
axis integrates q̈ = 0 and q̇ = 0 exactly); breakaway at F_s (Karnopp 1985); the passivity of
friction (dE/dt = −q̇ᵀ(F_v q̇ + f) ≤ 0); the agreement of the plant with itself at 1 and 16
RK4 substeps.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from numpy.testing import assert_allclose, assert_array_equal

from fmus.build import build_plant_fmu
from fmus.driver import FMUDriver
from identification import DynamicModel, load_robot
from workbench.simulation.closed_loop import ClosedLoopConfig, simulate_closed_loop
from workbench.simulation.controller import gains_from_model
from workbench.simulation.sensors import EncoderQuantization
from workbench.simulation.trajectories import SinusoidalTrajectory
from workbench.study.config import StudyConfig
from workbench.study.run import run_study

TS = 1e-3
REST = {
    "tx40": np.zeros(6),
    "tx40-elastic": np.zeros(6),
    "puma560": np.array([0.0, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0]),  # arm upright
}
"""Rest positions where every axis's |G| is below its F_s (checked in the tests)."""


@pytest.fixture(scope="module")
def build():
    """``build(robot, elastic=..., fmi_version=..., substeps=...)`` into the run's cache."""

    def make(name: str, **options):
        return build_plant_fmu(load_robot(name), **options)

    return make


def coulomb_levels(name: str, side: str = "joint") -> np.ndarray:
    """F_s (rigid), F_sa (elastic joint side) or F_sm (elastic motor side), N·m."""
    joints = load_robot(name).joints
    if side == "motor":
        return np.array([j.elastic.Fsm for j in joints])
    if name.endswith("elastic"):
        return np.array([j.elastic.Fsa for j in joints])
    return np.array([j.Fs for j in joints])


def gravity(name: str, q: np.ndarray) -> np.ndarray:
    """G(q) of the rigid model (the elastic robot's link gravity is the same G)."""
    model = DynamicModel(load_robot(name.removesuffix("-elastic")), evaluation="mapped")
    z = np.zeros((1, q.size))
    return model.inverse_dynamics(q[None], z, z)[0]


def run(fmu, n_steps: int, q0, *, tau_m=None, tau_ext=None, parameters=None) -> dict:
    """Step the plant open loop; the outputs by block name."""
    start = {f"q0[{j + 1}]": float(v) for j, v in enumerate(q0)} | dict(parameters or {})
    with FMUDriver(fmu, n_steps=n_steps, ts=TS, start_values=start) as driver:
        n = driver.n
        if tau_m is not None:
            driver.inputs[:, :n] = tau_m
        if tau_ext is not None:
            driver.inputs[:, n:] = tau_ext
        for k in range(n_steps):
            driver.step(k)
        names = ("q", "qd", "qdd", "theta", "thetad", "thetadd")
        return {
            b: driver.outputs[:, driver.columns(b)].copy()
            for b in names
            if driver.columns(b) is not None
        }


@pytest.mark.parametrize(
    ("name", "elastic", "version"),
    [
        ("tx40", False, "2.0"),
        ("tx40-elastic", True, "2.0"),
        ("tx40", False, "3.0"),
        ("tx40-elastic", True, "3.0"),
        ("puma560", False, "2.0"),
    ],
)
def test_plant_at_rest_under_gravity_below_friction_stays_exactly_still(
    build, name, elastic, version
):
    """10 s of zero torque from rest where |G| < F_s on every axis (motor side of the elastic
    plant: its spring carries G, so |G| < F_sm is asked). Reference: a stuck joint does not
    move. Tolerance: q (θ) constant to 1e-12 rad, q̇ = q̈ = 0 (θ̇ = θ̈ = 0) exactly."""
    q0 = REST[name]
    levels = coulomb_levels(name, "motor" if elastic else "joint")
    assert np.all(np.abs(gravity(name, q0)) < levels)  # precondition of the test
    fmu = build(name, elastic=elastic, fmi_version=version)
    assert validate_fmu(str(fmu)) == []
    out = run(fmu, 10_000, q0)
    for position, velocity, acceleration in (("q", "qd", "qdd"), ("theta", "thetad", "thetadd")):
        if position in out:
            assert_allclose(out[position], out[position][:1].repeat(10_001, 0), rtol=0, atol=1e-12)
            assert_array_equal(out[velocity], 0.0)
            assert_array_equal(out[acceleration], 0.0)


@pytest.mark.parametrize("axis", [0, 2, 5])
def test_rigid_axis_holds_at_0_9_fs_and_breaks_away_at_1_1_fs(build, axis):
    """Constant torque G(q0) + c F_s e_axis from rest at q0 = 0. Reference: Coulomb's law with
    a static level F_s (Karnopp 1985). c = 0.9: every axis stays stuck (q̇ = 0 exactly, 0.5 s);
    c = 1.1: the axis moves in the first step (q̇ > 0 on row 1), the way of the torque."""
    q0, fs = REST["tx40"], coulomb_levels("tx40")
    fmu = build("tx40")
    for factor, moves in ((0.9, False), (1.1, True)):
        tau = gravity("tx40", q0) + factor * fs * np.eye(6)[axis]
        out = run(fmu, 500, q0, tau_m=np.tile(tau, (500, 1)))
        if moves:
            assert out["qd"][1, axis] > 0.0 and out["qdd"][0, axis] > 0.0
        else:
            assert_array_equal(out["qd"], 0.0)
            assert_array_equal(out["q"], out["q"][:1].repeat(501, 0))


@pytest.mark.parametrize("side", ["joint", "motor"])
def test_elastic_sides_hold_at_0_9_and_break_away_at_1_1(build, side):
    """The elastic plant from its static equilibrium at q0 = 0: c F_sa on the joint side (as
    τ_ext) or G + c F_sm on the motor side (τ_m; the motor holds G through the spring), axis 1.
    Reference as above: c = 0.9 leaves both sides stuck for 0.5 s; c = 1.1 moves that side in the
    first step."""
    q0, fmu = REST["tx40-elastic"], build("tx40-elastic", elastic=True)
    fs = coulomb_levels("tx40-elastic", side)
    g = gravity("tx40-elastic", q0)
    for factor, moves in ((0.9, False), (1.1, True)):
        push = factor * fs * np.eye(6)[0]
        tau = {"tau_ext": push} if side == "joint" else {"tau_m": g + push}
        out = run(fmu, 500, q0, **{k: np.tile(v, (500, 1)) for k, v in tau.items()})
        velocity = out["qd" if side == "joint" else "thetad"]
        if moves:
            assert velocity[1, 0] > 0.0
        else:
            assert_array_equal(out["qd"], 0.0)
            assert_array_equal(out["thetad"], 0.0)


def reversing_run(fmu, *, substeps: int | None = None) -> dict:
    """Axis 1 of the rigid tx40 under 2 F_s cos(π t / 2 s) for 2 s (the others hold G): it
    slides forward, stops near 0.76 s, slides back from 4/3 s."""
    q0, fs = REST["tx40"], coulomb_levels("tx40")
    t = np.arange(2000) * TS
    tau = np.tile(gravity("tx40", q0), (t.size, 1))
    tau[:, 0] += 2.0 * fs[0] * np.cos(np.pi * t / 2.0)
    parameters = {} if substeps is None else {"substeps": substeps}
    return run(fmu, t.size, q0, tau_m=tau, parameters=parameters)


def test_torque_reversing_slowly_stops_the_axis_and_restarts_it_the_other_way(build):
    """Reference: Coulomb's law. The axis slides forward, stops once the torque has fallen
    inside ±F_s (q̇ = q̈ = 0 exactly on a run of rows, the position held), and slides back
    once the torque passes −F_s. The release is exact to the row: the torque is held over each
    step and the others are stuck, so the holding torque is G + 2 F_s cos(π k ts / 2) of the
    sample k, the last stuck row the first k with 2 cos(π k ts / 2) < −1 (1334). The stop row
    (760, checked against 16 substeps in the next test) is an event row: q̈ there is the
    acceleration at its start, q̇ reaches exactly 0 at the next row, and the stop time
    −q̇/q̈ lies inside the step."""
    out = reversing_run(build("tx40"))
    qd, qdd, q = out["qd"][:, 0], out["qdd"][:, 0], out["q"][:, 0]
    stuck = np.flatnonzero(qd[1:] == 0.0) + 1
    first, last = stuck[0], stuck[-1]
    k = np.arange(qd.size)
    assert last == np.flatnonzero(2.0 * np.cos(np.pi * k * TS / 2.0) < -1.0)[0]
    assert first == 761
    assert_array_equal(stuck, np.arange(first, last + 1))  # one stop, no chatter
    assert np.all(qd[1:first] > 0.0) and np.all(qd[last + 1 :] < 0.0)
    assert_array_equal(qdd[first:last], 0.0)
    assert qdd[last] < 0.0  # released at the sample: the first stage slides back
    assert_array_equal(q[first : last + 1], q[first])
    stop_time = -qd[first - 1] / qdd[first - 1]
    assert 0.0 < stop_time < TS


def test_stop_position_converges_in_the_substeps(build):
    """The reversing run with 1 and 16 RK4 substeps. Reference: the 16-substep run. The stops are
    located inside the step, so the whole trajectory agrees to the integrator's error, not to
    a step's worth of motion (~1e-3 rad here): tolerance 1e-9 rad on q (measured 3e-12)."""
    fmu = build("tx40")
    coarse, fine = reversing_run(fmu, substeps=1), reversing_run(fmu, substeps=16)
    assert_allclose(coarse["q"], fine["q"], rtol=0, atol=1e-9)
    stop_rows = [np.flatnonzero(r["qd"][1:, 0] == 0.0)[0] + 1 for r in (coarse, fine)]
    assert stop_rows == [761, 761]


def test_differencing_qd_and_integrating_qdd_agree(build):
    """Outputs consistent with the integration: while an axis slides under a constant torque,
    the trapezoid of the sampled q̈ gives the change of q̇ to the trapezoid's local error
    ts³/12 |d²q̈/dt²| (tolerance: twice that bound, d²q̈/dt² from second differences; ~2e-5 rad/s
    here, where the viscous decay is fast); the other axes stay stuck with q̈ = 0 exactly (no
    ±F_s/M jumps)."""
    q0, fs = REST["tx40"], coulomb_levels("tx40")
    tau = np.tile(gravity("tx40", q0) + 1.5 * fs * np.eye(6)[5], (400, 1))
    out = run(build("tx40"), 400, q0, tau_m=tau)
    qd, qdd = out["qd"][:, 5], out["qdd"][:, 5]
    bound = 2 * TS**3 / 12 * np.abs(np.diff(qdd[:-1], 2)).max() / TS**2
    assert_allclose(np.diff(qd[:-1]), TS * (qdd[:-2] + qdd[1:-1]) / 2, rtol=0, atol=bound)
    assert_array_equal(out["qdd"][:, :5], 0.0)


def position_errors(fmu, q0, tau, substeps, reference: int) -> list[float]:
    """max |q − q_ref| (and |θ − θ_ref|) per substep count, against ``reference`` substeps."""
    runs = [run(fmu, len(tau), q0, tau_m=tau, parameters={"substeps": s}) for s in substeps]
    fine = run(fmu, len(tau), q0, tau_m=tau, parameters={"substeps": reference})
    blocks = [b for b in ("q", "theta") if b in fine]
    return [max(np.abs(r[b] - fine[b]).max() for b in blocks) for r in runs]


def test_breakaway_under_changing_gravity_converges_at_fourth_order(build):
    """The rigid tx40 at q0 = (0, .3, 1.2, 0, 0, 0): axis 3 driven by G + 3 F_s, axis 2 by
    G + 0.9 F_s, which holds until axis 3's motion changes its gravity torque and it breaks
    away (row 137), inside a step. Reference: the 1024-substep run, and RK4's order: the error
    in q divides by 2⁴ = 16 per halving of the step once the breakaway is located inside it
    (measured 2.3e-11, 1.4e-12, 1.1e-13 rad at 1, 2, 4 substeps; the 8-substep error is at the
    rounding floor, 4e-14). Tolerance: a ratio ≥ 8 (half the order's 16) on the two halvings
    above the floor; a breakaway left to the next step's start measured 1.0 and 4.6."""
    q0, fs = np.array([0.0, 0.3, 1.2, 0.0, 0.0, 0.0]), coulomb_levels("tx40")
    tau = gravity("tx40", q0) + fs * (3.0 * np.eye(6)[2] + 0.9 * np.eye(6)[1])
    tau = np.tile(tau, (300, 1))
    fmu = build("tx40")
    out = run(fmu, 300, q0, tau_m=tau)
    assert np.flatnonzero(out["qd"][:, 1] != 0.0)[0] == 137  # the case breaks away late
    errors = position_errors(fmu, q0, tau, (1, 2, 4), reference=1024)
    assert errors[0] / errors[1] >= 8.0 and errors[1] / errors[2] >= 8.0, errors


def test_elastic_breakaway_through_the_spring_converges_at_fourth_order(build):
    """The elastic tx40 from its equilibrium at q0 = 0, motor 1 driven by G + 1.5 F_sm: the
    motor slides from the first step, the spring winds up and the joint side breaks away
    inside a step (row 3). Reference: the 256-substep run and RK4's order (error ratio 16 per
    halving; measured 15.7, 16.5, 16.3 from 1 to 8 substeps, 4.2e-9 rad at 4). Tolerance:
    ratio ≥ 8 on each halving from 2 to 8 substeps; left to the next step's start, the
    breakaway gave 1.18, 364 (a lucky cancellation) and 1.34."""
    q0, fsm = REST["tx40-elastic"], coulomb_levels("tx40-elastic", "motor")
    tau = np.tile(gravity("tx40-elastic", q0) + 1.5 * fsm * np.eye(6)[0], (300, 1))
    errors = position_errors(build("tx40-elastic", elastic=True), q0, tau, (2, 4, 8), 256)
    assert errors[0] / errors[1] >= 8.0 and errors[1] / errors[2] >= 8.0, errors


def test_kinetic_energy_decays_monotonically_to_zero_and_stays(build):
    """Axis 1 of the rigid tx40 spun up by 20 N·m for 0.2 s, then zero torque (others hold
    G(0); they stay stuck, so the potential energy is constant). Reference: friction is passive,
    dE/dt = −q̇ᵀ(F_v q̇ + f) ≤ 0. Tolerance: E_k non-increasing to rounding (1e-12 of its
    peak), exactly zero from the stop to the end (2 s)."""
    q0 = REST["tx40"]
    model = DynamicModel(load_robot("tx40"), evaluation="mapped")
    tau = np.tile(gravity("tx40", q0), (2000, 1))
    tau[:200, 0] += 20.0
    out = run(build("tx40"), 2000, q0, tau_m=tau)
    q, qd = out["q"], out["qd"]
    energy = 0.5 * np.einsum("ki,kij,kj->k", qd, model.mass_matrix(q), qd)
    after = energy[200:]
    assert after[0] > 0.1 and np.all(np.diff(after) <= 1e-12 * after[0])
    stopped = np.flatnonzero(after == 0.0)
    assert stopped.size > 0
    assert_array_equal(after[stopped[0] :], 0.0)


@pytest.mark.parametrize(
    ("name", "substeps", "reference"), [("tx40", (1, 2, 4), 16), ("tx40-elastic", (4, 8, 16), 64)]
)
def test_closed_loop_trajectories_converge_in_the_substeps(build, name, substeps, reference):
    """The closed loop (T1, PID) over its full 10 s, ideal encoders (κ = 0: with quantization,
    one encoder count flipping between two runs moves the loop by far more than RK4's error,
    2e-6 rad by 3.6 s), at the given RK4 substeps. Reference: the ``reference``-substep run and
    RK4's order — with every stop and breakaway located inside the step, the error in q divides
    by 16 per halving (measured rigid 1.2e-10, 7.6e-12, 4.7e-13 rad: ratios 16.4, 16.3;
    elastic 6.1e-6, 2.5e-7, 1.5e-8 rad: 24, 17). Tolerance: a ratio ≥ 8 (half the order's 16)
    per halving; with breakaways left to the step's start the elastic run gave 3.8, 9.4 (vs 128)."""
    elastic = name.endswith("elastic")
    robot = load_robot(name)
    config = ClosedLoopConfig(
        trajectory=SinusoidalTrajectory(),
        gains=gains_from_model(DynamicModel(robot, elastic=elastic, evaluation="mapped")),
        quantization=EncoderQuantization(joint=0.0, motor=0.0),
    )
    fine = simulate_closed_loop(build(name, elastic=elastic, substeps=reference), config)
    errors = [
        np.abs(
            simulate_closed_loop(build(name, elastic=elastic, substeps=s), config).q - fine.q
        ).max()
        for s in substeps
    ]
    assert errors[0] / errors[1] >= 8.0 and errors[1] / errors[2] >= 8.0, errors


STUDY = """
[study]
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 3.5
monte_carlo_draws = 20
observer_gains = []
fmu = "{fmu}"
[study.collision]
first = 0.5
spacing = 0.5
duration = 0.3
"""


def test_study_thresholds_converge_in_the_substeps(build, tmp_path):
    """The study's thresholds at the collisions and minimum detectable amplitudes with the plant
    at 1 and 16 RK4 substeps. Reference: the 16-substep study. Tolerance 2 % (the issue's)."""
    tables = []
    for substeps in (1, 16):
        path = tmp_path / f"study-{substeps}.toml"
        path.write_text(STUDY.format(fmu=build("tx40", substeps=substeps)))
        tables.append(run_study(StudyConfig.from_file(path)).collision)
    for column in ("threshold_at_collision", "min_detectable", "static_min_detectable"):
        assert_allclose(tables[0][column], tables[1][column], rtol=0.02)
