"""``workbench bench …``: benchmarks that print measured figures."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bench`` sub-command and its benchmarks.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser("bench", help="run a benchmark and print its figures")
    parser.add_argument("--json", action="store_true", help="print JSON (with no BENCHMARK)")
    parser.set_defaults(handler=run_all)
    benchmarks = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    dynamics = benchmarks.add_parser(
        "dynamics",
        help="compiled dynamic model vs a Pinocchio loop (µs per sample)",
        description="Base regressor, M and inverse dynamics per sample: compiled batch call, "
        "CasADi map and a Python loop over Pinocchio, measured in one run (needs 'pin').",
    )
    dynamics.add_argument("--robot", default="tx40", help="catalog robot (default tx40)")
    dynamics.add_argument("--samples", type=int, default=10_000, help="N (default 10000)")
    dynamics.add_argument("--repeats", type=int, default=5, help="timed repeats (median)")
    dynamics.add_argument("--json", action="store_true", help="print JSON")
    dynamics.set_defaults(handler=run_dynamics)
    cosim = benchmarks.add_parser(
        "cosim",
        help="closed-loop co-simulation vs the FMU's doStep and fmpy.simulate_fmu",
        description="On the rigid plant FMU over 10 s at 1 kHz: closed-loop steps per second "
        "(PID + quantization + recording), the FMU's own doStep cost and fmpy.simulate_fmu "
        "open loop, measured in one run.",
    )
    cosim.add_argument("--robot", default="tx40", help="catalog robot (default tx40)")
    cosim.add_argument("--duration", type=float, default=10.0, help="simulated s (default 10)")
    cosim.add_argument("--repeats", type=int, default=3, help="timed repeats (median)")
    cosim.add_argument("--json", action="store_true", help="print JSON")
    cosim.set_defaults(handler=run_cosim)
    identification = benchmarks.add_parser(
        "identification",
        help="OLS and WLS with covariance on 60 000 rows, and the excitation optimization",
        description="On tx40: ordinary and weighted least squares with covariance on 10 s of "
        "1 kHz data (10 000 samples x 6 joints, no decimation) and the IPOPT optimization of "
        "an exciting trajectory with its iteration count, measured in one run.",
    )
    identification.add_argument("--robot", default="tx40", help="catalog robot (default tx40)")
    identification.add_argument("--repeats", type=int, default=3, help="timed repeats (median)")
    identification.add_argument("--json", action="store_true", help="print JSON")
    identification.set_defaults(handler=run_identification)
    envelopes = benchmarks.add_parser(
        "envelopes",
        help="time of both envelopes on 10 s at 1 kHz, and of the default campaign",
        description="Parametric and differentiation envelopes on 10 s of co-simulated T1 data "
        "(median of repeats), and the whole default study timed once.",
    )
    envelopes.add_argument("--repeats", type=int, default=7, help="timed repeats (median)")
    envelopes.add_argument("--no-campaign", action="store_true", help="skip the campaign")
    envelopes.add_argument("--json", action="store_true", help="print JSON")
    envelopes.set_defaults(handler=run_envelopes)
    campaign = benchmarks.add_parser(
        "campaign",
        help="a 32-run campaign in-process and on a 2-worker Dask LocalCluster",
        description="The same 32 short runs (4 s of co-simulation each) in-process and on a "
        "LocalCluster of one-thread workers, measured in one run: both times, the speed-up, "
        "the cluster's start and warm-up, and the Dask path's per-run overhead.",
    )
    campaign.add_argument("--workers", type=int, default=2, help="Dask workers (default 2)")
    campaign.add_argument("--json", action="store_true", help="print JSON")
    campaign.set_defaults(handler=run_campaign)
    observer = benchmarks.add_parser(
        "observer",
        help="momentum-observer residual and both envelopes on 10 s at 1 kHz",
        description="The generalized-momentum observer's residual and its parametric and "
        "differentiation envelopes on 10 s of co-simulated T1 data (median of repeats).",
    )
    observer.add_argument("--repeats", type=int, default=7, help="timed repeats (median)")
    observer.add_argument("--json", action="store_true", help="print JSON")
    observer.set_defaults(handler=run_observer)


def run_dynamics(args: argparse.Namespace) -> int:
    """Run ``bench dynamics`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.dynamics import benchmark_dynamics, format_dynamics_benchmark

    result = benchmark_dynamics(args.robot, n_samples=args.samples, repeats=args.repeats)
    print(json.dumps(result, indent=2) if args.json else format_dynamics_benchmark(result))
    return 0


def run_cosim(args: argparse.Namespace) -> int:
    """Run ``bench cosim`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.cosim import benchmark_cosim, format_cosim_benchmark

    result = benchmark_cosim(args.robot, duration=args.duration, repeats=args.repeats)
    print(json.dumps(result, indent=2) if args.json else format_cosim_benchmark(result))
    return 0


def run_envelopes(args: argparse.Namespace) -> int:
    """Run ``bench envelopes`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.envelopes import benchmark_envelopes, format_envelopes_benchmark

    result = benchmark_envelopes(repeats=args.repeats, campaign=not args.no_campaign)
    print(json.dumps(result, indent=2) if args.json else format_envelopes_benchmark(result))
    return 0


def run_campaign(args: argparse.Namespace) -> int:
    """Run ``bench campaign`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.campaign import benchmark_campaign, format_campaign_benchmark
    from workbench.commands.campaign import quiet_dask_logs

    quiet_dask_logs(verbose=args.verbose)
    result = benchmark_campaign(workers=args.workers)
    print(json.dumps(result, indent=2) if args.json else format_campaign_benchmark(result))
    return 0


def run_identification(args: argparse.Namespace) -> int:
    """Run ``bench identification`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.identification import (
        benchmark_identification,
        format_identification_benchmark,
    )

    result = benchmark_identification(args.robot, repeats=args.repeats)
    print(json.dumps(result, indent=2) if args.json else format_identification_benchmark(result))
    return 0


def run_observer(args: argparse.Namespace) -> int:
    """Run ``bench observer`` and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.observer import benchmark_observer, format_observer_benchmark

    result = benchmark_observer(repeats=args.repeats)
    print(json.dumps(result, indent=2) if args.json else format_observer_benchmark(result))
    return 0


ALL_BENCHMARKS = ("dynamics", "cosim", "identification", "envelopes", "observer", "campaign")
"""What ``workbench bench`` runs with no BENCHMARK, in this order, each with its defaults."""


def run_all(args: argparse.Namespace) -> int:
    """Run every benchmark with its defaults and print them in one object (``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.campaign import benchmark_campaign
    from workbench.bench.cosim import benchmark_cosim
    from workbench.bench.dynamics import benchmark_dynamics
    from workbench.bench.envelopes import benchmark_envelopes
    from workbench.bench.identification import benchmark_identification
    from workbench.bench.observer import benchmark_observer

    functions = {
        "dynamics": lambda: benchmark_dynamics("tx40"),
        "cosim": lambda: benchmark_cosim("tx40"),
        "identification": lambda: benchmark_identification("tx40"),
        "envelopes": benchmark_envelopes,
        "observer": benchmark_observer,
        "campaign": benchmark_campaign,
    }
    results = {}
    for name in ALL_BENCHMARKS:
        results[name] = functions[name]()
        if not args.json:
            print(f"{name}: {json.dumps(results[name])}", flush=True)
    if args.json:
        print(json.dumps(results, indent=2))
    return 0
