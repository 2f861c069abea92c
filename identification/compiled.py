"""Evaluating CasADi functions over many samples without a Python loop per sample.

Two evaluators share one interface, ``evaluate(name, inputs, n_samples) -> outputs``:

- :class:`CompiledLibrary` generates C for a set of CasADi functions, adds a small batch loop per
  function, compiles it with the system C compiler into a shared library cached on disk by the
  hash of its source (:mod:`identification.toolchain`), and calls it through ctypes on numpy
  buffers (preallocated outputs), its samples split over :func:`evaluation_threads` threads.
  This is the fast path: CasADi's Python boundary, not the arithmetic, dominates vectorized
  evaluation.
- :class:`MappedFunctions` evaluates with CasADi's ``Function.map`` (no compiler needed).

Every input is either batched, shape ``(N, size)``, or shared by all samples, shape ``(size,)``.
Every output comes back as ``(N, size)`` in CasADi's column-major order of the output matrix.
"""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from filters.errors import ConfigError, DimensionError, ToolchainError
from identification.toolchain import (
    build_library,
    library_path,
)

MAX_THREADS = 8
"""Most threads a batch call splits its samples over."""

THREADS_VARIABLE = "IMPACT_WORKBENCH_THREADS"
"""Environment variable that sets the threads of a batch call (default: the usable cores, at
most :data:`MAX_THREADS`)."""

MIN_SAMPLES_PER_THREAD = 1024
"""A batch call takes another thread only for this many more samples (starting a thread costs
far more than one sample of the regressor, about half a µs on the 2-core reference machine)."""

SAMPLES_PER_TAKE = 128
"""Consecutive samples a thread of a batch call takes at a time."""

_PREAMBLE = f"""#include <stdlib.h>
#include <pthread.h>
#define MAX_THREADS {MAX_THREADS}
#define CHUNK {SAMPLES_PER_TAKE}
"""

_BATCH_TEMPLATE = """
typedef struct {{
  casadi_int n_samples, next, failed;  /* next: first sample not yet taken (atomic) */
  const casadi_real** inputs;
  const casadi_int* in_strides;
  casadi_real** outputs;
  const casadi_int* out_strides;
}} {name}_shared;

typedef struct {{
  {name}_shared* shared;
  int status;
}} {name}_worker;

/* Takes CHUNK consecutive samples at a time until none is left, so that a thread the system
 * runs late only leaves its share to the others. status: 0, -1 (no memory) or 1 + the first
 * sample it failed at. */
static void* {name}_samples(void* data) {{
  {name}_worker* worker = ({name}_worker*)data;
  {name}_shared* shared = worker->shared;
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, k, first, last;
  int status = 0;
  {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg + 1));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res + 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  if (!arg || !res || !iw || !w) status = -1;
  while (status == 0 && !__atomic_load_n(&shared->failed, __ATOMIC_RELAXED)) {{
    first = __atomic_fetch_add(&shared->next, CHUNK, __ATOMIC_RELAXED);
    if (first >= shared->n_samples) break;
    last = first + CHUNK < shared->n_samples ? first + CHUNK : shared->n_samples;
    for (k = first; k < last && status == 0; ++k) {{
      for (i = 0; i < {n_in}; ++i) arg[i] = shared->inputs[i] + k * shared->in_strides[i];
      for (i = 0; i < {n_out}; ++i) res[i] = shared->outputs[i] + k * shared->out_strides[i];
      if ({name}(arg, res, iw, w, 0)) status = (int)(k + 1);
    }}
  }}
  if (status) __atomic_store_n(&shared->failed, 1, __ATOMIC_RELAXED);
  free(arg); free(res); free(iw); free(w);
  worker->status = status;
  return NULL;
}}

CASADI_SYMBOL_EXPORT int {name}_batch(casadi_int n_samples, const casadi_real** inputs,
                                      const casadi_int* in_strides, casadi_real** outputs,
                                      const casadi_int* out_strides, casadi_int threads) {{
  {name}_shared shared = {{n_samples, 0, 0, inputs, in_strides, outputs, out_strides}};
  {name}_worker workers[MAX_THREADS];
  pthread_t ids[MAX_THREADS];
  int started[MAX_THREADS], status = 0;
  casadi_int t;
  if (threads < 1) threads = 1;
  if (threads > MAX_THREADS) threads = MAX_THREADS;
  for (t = 0; t < threads; ++t) {{
    workers[t].shared = &shared;
    workers[t].status = 0;
    started[t] = t > 0 && pthread_create(&ids[t], NULL, {name}_samples, &workers[t]) == 0;
  }}
  {name}_samples(&workers[0]);
  for (t = 1; t < threads; ++t)
    if (started[t]) pthread_join(ids[t], NULL);
  for (t = 0; t < threads; ++t) {{  /* an allocation failure, else the first failed sample */
    if (workers[t].status < 0) return -1;
    if (workers[t].status > 0 && (status == 0 || workers[t].status < status))
      status = workers[t].status;
  }}
  return status;
}}
"""


_one_thread_users = 0
_one_thread_lock = threading.Lock()


@contextmanager
def one_thread() -> Iterator[None]:
    """A context in which :func:`evaluation_threads` is 1, for whatever runs in the process.

    For work that is parallel across runs already (a campaign's executors): a thread per run.

    Yields
    ------
    None
    """
    global _one_thread_users
    with _one_thread_lock:
        _one_thread_users += 1
    try:
        yield
    finally:
        with _one_thread_lock:
            _one_thread_users -= 1


def evaluation_threads() -> int:
    """Threads a batch call splits its samples over.

    Each sample is evaluated alone by the same code whatever the thread, so the numbers do not
    depend on this count.

    Returns
    -------
    int
        1 inside :func:`one_thread`; else ``$IMPACT_WORKBENCH_THREADS`` when set
        (1 … :data:`MAX_THREADS`), else the cores this process may use, at most
        :data:`MAX_THREADS`.

    Raises
    ------
    ConfigError
        When the variable is set to something else than a whole number ≥ 1.
    """
    if _one_thread_users:
        return 1
    configured = os.environ.get(THREADS_VARIABLE)
    if configured is None:
        return min(len(os.sched_getaffinity(0)), MAX_THREADS)
    try:
        threads = int(configured)
    except ValueError:
        threads = 0
    if threads < 1:
        raise ConfigError(f"${THREADS_VARIABLE} = {configured!r}: expected a whole number ≥ 1")
    return min(threads, MAX_THREADS)


@dataclass(frozen=True)
class _Signature:
    """A function's name and the names and sizes (entries per sample) of its inputs and
    outputs, read from CasADi once rather than at every evaluation."""

    name: str
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, function: ca.Function) -> _Signature:
        return cls(
            function.name(),
            tuple(
                (function.name_in(i), function.size1_in(i) * function.size2_in(i))
                for i in range(function.n_in())
            ),
            tuple(
                (function.name_out(i), function.size1_out(i) * function.size2_out(i))
                for i in range(function.n_out())
            ),
        )


def _check_inputs(signature: _Signature, inputs: Sequence[np.ndarray], n_samples: int):
    if len(inputs) != len(signature.inputs):
        raise DimensionError(
            f"{signature.name}: {len(inputs)} input arrays, expected {len(signature.inputs)} "
            f"({', '.join(name for name, _ in signature.inputs)})"
        )
    arrays = []
    for (name, size), array in zip(signature.inputs, inputs, strict=True):
        array = np.ascontiguousarray(array, dtype=float)
        if array.shape not in ((n_samples, size), (size,)):
            raise DimensionError(
                f"{signature.name} input {name}: shape {array.shape}, "
                f"expected ({n_samples}, {size}) or ({size},)"
            )
        arrays.append(array)
    return arrays


def _output_arrays(signature: _Signature, n_samples: int, given) -> list[np.ndarray]:
    """New output arrays, or the given ones once checked (C-contiguous float64, right shape)."""
    shapes = [(n_samples, size) for _, size in signature.outputs]
    if given is None:
        return [np.empty(shape) for shape in shapes]
    given = list(given)
    for (name, _), array, shape in zip(signature.outputs, given, shapes, strict=True):
        if array.shape != shape or array.dtype != float or not array.flags.c_contiguous:
            raise DimensionError(
                f"{signature.name} output {name}: {array.shape} "
                f"{array.dtype}, expected C-contiguous float64 {shape}"
            )
        if not array.flags.writeable:
            raise DimensionError(f"{signature.name} output {name}: read-only")
    return given


class MappedFunctions:
    """Evaluate CasADi functions over samples with ``Function.map`` (no compiler).

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions with dense inputs and outputs.
    """

    def __init__(self, functions: Sequence[ca.Function]):
        self._functions = {function.name(): function for function in functions}
        self._signatures = {name: _Signature.of(f) for name, f in self._functions.items()}

    def evaluate(
        self,
        name: str,
        inputs: Sequence[np.ndarray],
        n_samples: int,
        outputs: Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """Evaluate function ``name`` on ``n_samples`` samples (see the module docstring).

        Parameters
        ----------
        name : str
            Name of one of the functions.
        inputs : sequence of numpy.ndarray
            One array per function input, ``(n_samples, size)`` or ``(size,)`` (shared).
        n_samples : int
            Number of samples N.
        outputs : sequence of numpy.ndarray, optional
            Arrays to copy the outputs into, each C-contiguous float64 ``(n_samples, size)``.

        Returns
        -------
        list of numpy.ndarray
            One ``(n_samples, size)`` array per function output, in CasADi's column-major order
            of the output matrix (``outputs`` when given).

        Raises
        ------
        DimensionError
            When an input or a given output has another shape, or the inputs are not one per
            function input.
        """
        function, signature = self._functions[name], self._signatures[name]
        arrays = _check_inputs(signature, inputs, n_samples)
        given = None if outputs is None else _output_arrays(signature, n_samples, outputs)
        mapped = function.map(n_samples, "serial")
        columns = [a.T if a.ndim == 2 else np.tile(a[:, None], (1, n_samples)) for a in arrays]
        results = mapped(*columns)
        if function.n_out() == 1:
            results = [results]
        outputs = []
        for index, result in enumerate(results):
            rows, columns_out = function.size1_out(index), function.size2_out(index)
            # map stacks the samples' (rows × columns) outputs side by side.
            blocks = np.asarray(result.full()).reshape(rows, n_samples, columns_out)
            outputs.append(blocks.transpose(1, 2, 0).reshape(n_samples, rows * columns_out))
        if given is not None:
            for target, output in zip(given, outputs, strict=True):
                target[...] = output
            return given
        return outputs


class CompiledLibrary:
    """CasADi functions compiled to one shared library, evaluated through ctypes.

    The library is built on the first evaluation (never at construction), in the cache folder
    under the SHA-256 of its C source and compile command, and reused by any later process.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions with dense inputs and outputs.
    label : str
        A readable prefix for the cached file names.
    compiler : str, optional
        C compiler command; default :func:`identification.toolchain.c_compiler`.

    Raises
    ------
    ToolchainError
        On evaluation, when no C compiler is found or compilation fails.
    """

    def __init__(
        self, functions: Sequence[ca.Function], *, label: str, compiler: str | None = None
    ):
        self._functions = {function.name(): function for function in functions}
        self._signatures = {name: _Signature.of(f) for name, f in self._functions.items()}
        self._label = label
        self._compiler = compiler
        self._library: ctypes.CDLL | None = None
        self._entry_points: dict[str, ctypes._CFuncPtr] = {}

    @cached_property
    def source(self) -> str:
        """The C source: CasADi's generated code and one batch loop per function."""
        generator = ca.CodeGenerator(f"{self._label}.c", {"with_header": False})
        for function in self._functions.values():
            generator.add(function)
        parts = [_PREAMBLE, generator.dump()]
        for name, function in self._functions.items():
            parts.append(
                _BATCH_TEMPLATE.format(name=name, n_in=function.n_in(), n_out=function.n_out())
            )
        return "".join(parts)

    def library_path(self) -> Path:
        """Where the compiled library is (or will be) cached.

        Returns
        -------
        pathlib.Path
            See :func:`identification.toolchain.library_path`.
        """
        return library_path(self.source, label=self._label, compiler=self._compiler)

    def build(self) -> Path:
        """Compile the library unless the cache has it; return its path.

        Returns
        -------
        pathlib.Path
            The cached library.

        Raises
        ------
        ToolchainError
            When no C compiler is found or compilation fails.
        """
        return build_library(self.source, label=self._label, compiler=self._compiler)

    def _entry_point(self, name: str):
        if self._library is None:
            self._library = ctypes.CDLL(str(self.build()))
        if name not in self._entry_points:
            entry = getattr(self._library, f"{name}_batch")
            entry.restype = ctypes.c_int
            entry.argtypes = [
                ctypes.c_longlong,
                ctypes.c_void_p,
                ctypes.c_void_p,
                ctypes.c_void_p,
                ctypes.c_void_p,
                ctypes.c_longlong,
            ]
            self._entry_points[name] = entry
        return self._entry_points[name]

    def evaluate(
        self,
        name: str,
        inputs: Sequence[np.ndarray],
        n_samples: int,
        outputs: Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """Evaluate function ``name`` on ``n_samples`` samples (see the module docstring).

        The library is built (or loaded from the cache) on the first call.

        Parameters
        ----------
        name : str
            Name of one of the functions.
        inputs : sequence of numpy.ndarray
            One array per function input, ``(n_samples, size)`` or ``(size,)`` (shared).
        n_samples : int
            Number of samples N.
        outputs : sequence of numpy.ndarray, optional
            Arrays to write the outputs into, each C-contiguous float64 ``(n_samples, size)``
            (default: new ones).

        Returns
        -------
        list of numpy.ndarray
            One ``(n_samples, size)`` array per function output, in CasADi's column-major order
            of the output matrix (``outputs`` when given).

        Raises
        ------
        DimensionError
            When an input or a given output has another shape, or the inputs are not one per
            function input.
        ToolchainError
            When no C compiler is found, compilation fails, or the function fails at a sample.
        """
        signature = self._signatures[name]
        arrays = _check_inputs(signature, inputs, n_samples)
        outputs = _output_arrays(signature, n_samples, outputs)
        in_pointers = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        in_strides = (ctypes.c_longlong * len(arrays))(
            *[a.shape[1] if a.ndim == 2 else 0 for a in arrays]
        )
        out_pointers = (ctypes.c_void_p * len(outputs))(*[o.ctypes.data for o in outputs])
        out_strides = (ctypes.c_longlong * len(outputs))(*[o.shape[1] for o in outputs])
        threads = 1
        if n_samples >= 2 * MIN_SAMPLES_PER_THREAD:  # (a single sample asks nothing more)
            threads = min(evaluation_threads(), n_samples // MIN_SAMPLES_PER_THREAD)
        status = self._entry_point(name)(
            n_samples, in_pointers, in_strides, out_pointers, out_strides, threads
        )
        if status != 0:
            raise ToolchainError(f"compiled {name} failed at sample {status - 1}")
        return outputs
