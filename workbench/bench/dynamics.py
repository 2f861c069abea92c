"""``workbench bench dynamics``: the compiled dynamic model against a Pinocchio loop.

For one robot and N random samples measured in the same run: µs per sample of the base
regressor, of M and of the inverse dynamics, evaluated by the project's compiled batch call, by
CasADi's ``Function.map`` and by a Python loop over Pinocchio (``computeJointTorqueRegressor``,
``crba``, ``rnea``), with the ratios. The three are timed in rounds, one run of each per round
after one warm-up (compilation is excluded: it is cached on disk): each time is the median over
the rounds, each ratio the median of the rounds' ratios, so that a slow spell of the machine
falls on both sides of a ratio.
"""

from __future__ import annotations

import statistics

import numpy as np

from identification import DynamicModel, load_robot
from workbench.bench.pinocchio_peer import PinocchioPeer, UrdfPinocchioPeer
from workbench.bench.timing import interleaved_seconds

REGRESSOR_TARGET_RATIO = 12.0
"""The compiled base regressor, written into a preallocated array, against the Pinocchio loop."""


def benchmark_dynamics(
    robot_name: str = "tx40", *, n_samples: int = 10_000, repeats: int = 9, seed: int = 0
) -> dict:
    """Measure the dynamic model's evaluation speed against Pinocchio.

    Parameters
    ----------
    robot_name : str
        A catalog robot or robot file (its rigid model); a URDF robot is compared with
        Pinocchio's own reading of the same URDF.
    n_samples : int
        Samples per evaluation (N).
    repeats : int
        Timing rounds (module docstring).
    seed : int
        Seed of the random states.

    Returns
    -------
    dict
        ``{"robot", "n_samples", "repeats", "us_per_sample": {method: {quantity: µs}},
        "ratio_pin_loop_over_compiled": {quantity: ratio}, "max_abs_difference": {...}}``.
    """
    robot = load_robot(robot_name)
    compiled = DynamicModel(robot, evaluation="compiled")
    compiled.compile()
    mapped = DynamicModel(robot, evaluation="mapped")
    peer = UrdfPinocchioPeer(robot) if robot.urdf is not None else PinocchioPeer(robot.source)
    rng = np.random.default_rng(seed)
    limits = robot.q_limits
    q = rng.uniform(limits[:, 0], limits[:, 1], size=(n_samples, robot.n))
    qd, qdd = (rng.uniform(-2.0, 2.0, size=(n_samples, robot.n)) for _ in range(2))

    def pin_loop(function, *arrays):
        return lambda: [function(*row) for row in zip(*arrays, strict=True)]

    pin = peer.pin
    regressor_out = np.empty((n_samples, robot.n, compiled.n_b))  # written in place, every call
    cases = {
        "compiled": {
            "regressor": lambda: compiled.regressor(q, qd, qdd, out=regressor_out),
            "mass_matrix": lambda: compiled.mass_matrix(q),
            "inverse_dynamics": lambda: compiled.inverse_dynamics(q, qd, qdd),
        },
        "casadi_map": {
            "regressor": lambda: mapped.regressor(q, qd, qdd),
            "mass_matrix": lambda: mapped.mass_matrix(q),
            "inverse_dynamics": lambda: mapped.inverse_dynamics(q, qd, qdd),
        },
        "pin_loop": {
            "regressor": pin_loop(
                lambda *s: pin.computeJointTorqueRegressor(peer.model, peer.data, *s), q, qd, qdd
            ),
            "mass_matrix": pin_loop(lambda s: pin.crba(peer.model, peer.data, s), q),
            "inverse_dynamics": pin_loop(
                lambda *s: pin.rnea(peer.model, peer.data, *s), q, qd, qdd
            ),
        },
    }
    timed = {
        quantity: interleaved_seconds(
            {method: cases[method][quantity] for method in cases}, repeats
        )
        for quantity in cases["compiled"]
    }
    per_sample = {
        method: {
            quantity: 1e6 * statistics.median(durations[method]) / n_samples
            for quantity, durations in timed.items()
        }
        for method in cases
    }
    ratios = {  # the median of the rounds' ratios: each round's pair timed side by side
        quantity: statistics.median(
            pin / compiled
            for pin, compiled in zip(durations["pin_loop"], durations["compiled"], strict=True)
        )
        for quantity, durations in timed.items()
    }
    check = slice(0, min(n_samples, 200))
    tau = compiled.inverse_dynamics(q[check], qd[check], qdd[check])
    tau_peer = np.array(
        [peer.inverse_dynamics(*row) for row in zip(q[check], qd[check], qdd[check], strict=True)]
    )
    return {
        "robot": robot_name,
        "n_samples": n_samples,
        "repeats": repeats,
        "us_per_sample": per_sample,
        "ratio_pin_loop_over_compiled": ratios,
        "max_abs_difference": {"inverse_dynamics_vs_pin": float(np.max(np.abs(tau - tau_peer)))},
        "regressor_target_ratio": REGRESSOR_TARGET_RATIO,
        "met": {"regressor": ratios["regressor"] >= REGRESSOR_TARGET_RATIO},
    }


def format_dynamics_benchmark(result: dict) -> str:
    """A plain-text table of :func:`benchmark_dynamics`'s result.

    Parameters
    ----------
    result : dict
        What :func:`benchmark_dynamics` returns.

    Returns
    -------
    str
        The table, one quantity a line.
    """
    lines = [
        f"dynamics of {result['robot']}: µs per sample, N = {result['n_samples']}, "
        f"median of {result['repeats']} rounds",
        f"{'quantity':<18}{'compiled':>10}{'casadi map':>12}{'pin loop':>10}{'pin/compiled':>14}",
    ]
    per_sample = result["us_per_sample"]
    for quantity, ratio in result["ratio_pin_loop_over_compiled"].items():
        lines.append(
            f"{quantity:<18}{per_sample['compiled'][quantity]:>10.3f}"
            f"{per_sample['casadi_map'][quantity]:>12.3f}{per_sample['pin_loop'][quantity]:>10.3f}"
            f"{ratio:>13.1f}x"
        )
    difference = result["max_abs_difference"]["inverse_dynamics_vs_pin"]
    lines.append(f"max |τ − τ_pin| over the first samples: {difference:.2e} N·m")
    lines.append(
        f"target: the base regressor ≥ {result['regressor_target_ratio']:g}× the pin loop: "
        f"{'met' if result['met']['regressor'] else 'not met'}"
    )
    return "\n".join(lines)
