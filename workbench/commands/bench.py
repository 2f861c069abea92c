"""``workbench bench …``: benchmarks that print measured figures.

Each benchmark NAME is declared once in :data:`BENCHMARKS`: its help and the options it passes
to ``workbench.bench.NAME.benchmark_NAME``; an option left out keeps that function's default,
and ``format_NAME_benchmark`` prints its figures (JSON with ``--json``). Every result gets the
load of the machine during its run (``machine``: :mod:`workbench.bench.machine`), printed after
its figures.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Option:
    """A command-line option of a benchmark, passed on as a keyword argument.

    Parameters
    ----------
    flag : str
        The option (``"--samples"``).
    keyword : str
        The benchmark function's parameter it sets (``"n_samples"``).
    help : str
        Its help line.
    kind : type
        Its type (with ``const`` unset).
    const : object, optional
        A flag without a value that sets ``keyword`` to this.
    zero_allowed : bool
        Accept 0 (e.g. ``--log-seconds 0``: skip); every value is otherwise a finite number
        above zero (argparse names the option and the value it refuses).
    """

    flag: str
    keyword: str
    help: str
    kind: type = int
    const: Any = None
    zero_allowed: bool = False

    def parse(self, text: str):
        """The option's value from its text (a number finite and above zero, or zero if allowed).

        Parameters
        ----------
        text : str
            What follows the flag on the command line.

        Returns
        -------
        int, float or str
            The value, of type :attr:`kind`.

        Raises
        ------
        argparse.ArgumentTypeError
            For text that is no number of the kind, or a value out of range.
        """
        if self.kind is str:
            return text
        what = "a whole number" if self.kind is int else "a number"
        bound = "≥ 0" if self.zero_allowed else "> 0"
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} {bound}, got {text!r}") from None
        if not math.isfinite(value) or value < 0 or (value == 0 and not self.zero_allowed):
            raise argparse.ArgumentTypeError(f"expected {what} {bound}, got {text!r}")
        return value

    def add_to(self, parser: argparse.ArgumentParser) -> None:
        """Add the option to a sub-command's parser (absent: None, the function's default).

        Parameters
        ----------
        parser : argparse.ArgumentParser
            The benchmark's parser.
        """
        if self.const is not None:
            parser.add_argument(self.flag, dest=self.keyword, action="store_const",
                                const=self.const, help=self.help)  # fmt: skip
        else:
            metavar = self.flag.lstrip("-").upper()
            parser.add_argument(
                self.flag, dest=self.keyword, type=self.parse, metavar=metavar, help=self.help
            )


@dataclass(frozen=True)
class Benchmark:
    """One ``workbench bench NAME``.

    Parameters
    ----------
    help : str
        The one-line help.
    description : str
        What it measures, in one run.
    options : tuple of Option
        Its options besides ``--json``.
    dask : bool
        It starts a Dask cluster (whose INFO logs are kept off the terminal unless ``-v``).
    """

    help: str
    description: str
    options: tuple[Option, ...] = ()
    dask: bool = False


ROBOT = Option("--robot", "robot_name", "catalog robot", kind=str)
REPEATS = Option("--repeats", "repeats", "timed repeats (median)")
BENCHMARKS = {
    "dynamics": Benchmark(
        "compiled dynamic model vs a Pinocchio loop (µs per sample)",
        "Base regressor, M and inverse dynamics per sample: compiled batch call, CasADi map and "
        "a Python loop over Pinocchio, measured in one run (needs 'pin').",
        (ROBOT, Option("--samples", "n_samples", "N samples"), REPEATS),
    ),
    "cosim": Benchmark(
        "closed-loop co-simulation vs the FMU's doStep and fmpy.simulate_fmu",
        "On the rigid plant FMU over 10 s at 1 kHz: closed-loop steps per second (PID + "
        "quantization + recording), the FMU's own doStep cost and fmpy.simulate_fmu open loop, "
        "measured in one run.",
        (ROBOT, Option("--duration", "duration", "simulated s", kind=float), REPEATS),
    ),
    "identification": Benchmark(
        "OLS and WLS with covariance on 60 000 rows, and the excitation optimization",
        "On tx40: ordinary and weighted least squares with covariance on 10 s of 1 kHz data "
        "(10 000 samples x 6 joints, no decimation) and the IPOPT optimization of an exciting "
        "trajectory with its iteration count, measured in one run.",
        (ROBOT, REPEATS),
    ),
    "envelopes": Benchmark(
        "time of both envelopes on 10 s at 1 kHz, and of the default campaign",
        "Parametric and differentiation envelopes on 10 s of co-simulated T1 data (median of "
        "repeats), and the whole default study run three times beside its own co-simulations "
        "(the median ratio reported).",
        (REPEATS, Option("--no-campaign", "campaign", "skip the campaign", const=False)),
    ),
    "observer": Benchmark(
        "momentum-observer residual and both envelopes on 10 s at 1 kHz",
        "The generalized-momentum observer's residual and its parametric and differentiation "
        "envelopes on 10 s of co-simulated T1 data (median of repeats).",
        (REPEATS,),
    ),
    "kalman": Benchmark(
        "Kalman detector's filter and threshold on 10 s at 1 kHz, beside the observer",
        "The Kalman detector's estimate and threshold with the time-varying and the steady-state "
        "gain on 10 s of co-simulated T1 data (median of repeats), and the momentum observer "
        "with its envelopes on the same data in the same run (target >= 100x real time).",
        (REPEATS,),
    ),
    "scale": Benchmark(
        "study time and peak memory against the length of its data (10, 60, 300 s)",
        "A study of T1, U1, D1 and one observer on 10 s, 60 s and 300 s of data, each in its "
        "own process: wall time and peak RSS per run, and the slopes per second of data "
        "(the RSS beyond the recorded signals' own).",
    ),
    "campaign": Benchmark(
        "a 32-run campaign in-process and on a 2-worker Dask LocalCluster",
        "The same 32 short runs (4 s of co-simulation each) in-process and on a LocalCluster of "
        "one-thread workers, measured in one run: both times, the speed-up, the cluster's start "
        "and warm-up, and the Dask path's per-run overhead.",
        (Option("--workers", "workers", "Dask workers"),),
        dask=True,
    ),
    "detector": Benchmark(
        "online detector: FMU and C library per sample beside the plant, Python, detect",
        "The detector FMU's fmi2DoStep and the generated C library's detector_step (µs per "
        "sample) beside the plant FMU's fmi2DoStep in the same run (target <= 2x), the FMI 3.0 "
        "detector FMU's fmi3DoStep beside the FMI 3.0 plant FMU's (target <= 2x), the Python "
        "chunked path in samples/s (target >= 100x real time), and workbench detect on a long "
        "log (default one hour at 1 kHz): its time and peak memory (target <= 1 GB).",
        (
            Option("--steps", "n_steps", "steps per timed loop"),
            REPEATS,
            Option(
                "--log-seconds",
                "log_seconds",
                "length of the detect log (0: skip)",
                float,
                zero_allowed=True,
            ),
        ),
    ),
}
"""The benchmarks by name, in the order ``workbench bench`` runs them with no BENCHMARK."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bench`` sub-command and its benchmarks.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command collection of the ``workbench`` parser.
    """
    parser = subparsers.add_parser("bench", help="run a benchmark and print its figures")
    parser.add_argument("--json", action="store_true", help="print JSON (with no BENCHMARK)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(handler=run_all)
    benchmarks = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    for name, benchmark in BENCHMARKS.items():
        sub = benchmarks.add_parser(
            name,
            help=benchmark.help,
            description=f"{benchmark.description} Options left out keep the defaults of "
            f"workbench.bench.{name}.benchmark_{name}.",
        )
        for option in benchmark.options:
            option.add_to(sub)
        sub.add_argument("--json", action="store_true", help="print JSON")
        sub.add_argument("--quiet", action="store_true", help="no progress output")
        sub.set_defaults(handler=run_benchmark)


def _module(name: str):
    return importlib.import_module(f"workbench.bench.{name}")


def run_benchmark(args: argparse.Namespace) -> int:
    """Run ``bench NAME`` with the options given and print its figures (JSON with ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        Exit status 0.
    """
    from workbench.bench.machine import machine_load
    from workbench.progress import working

    name = args.benchmark
    benchmark, module = BENCHMARKS[name], _module(name)
    if benchmark.dask:
        from workbench.commands.campaign import quiet_dask_logs

        quiet_dask_logs(verbose=args.verbose)
    given = {o.keyword: getattr(args, o.keyword) for o in benchmark.options}
    with working(f"bench {name}", quiet=args.quiet), machine_load() as load:
        result = getattr(module, f"benchmark_{name}")(
            **{keyword: value for keyword, value in given.items() if value is not None}
        )
    result["machine"] = load.to_dict()
    text = getattr(module, f"format_{name}_benchmark")
    print(json.dumps(result, indent=2) if args.json else f"{text(result)}\n{load.line()}")
    return 0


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
    from workbench.bench.machine import machine_load
    from workbench.progress import working

    results = {}
    for name in BENCHMARKS:
        with working(f"bench {name}", quiet=args.quiet), machine_load() as load:
            results[name] = getattr(_module(name), f"benchmark_{name}")()
        results[name]["machine"] = load.to_dict()
        if not args.json:
            print(f"{name}: {json.dumps(results[name])}", flush=True)
    if args.json:
        print(json.dumps(results, indent=2))
    return 0
