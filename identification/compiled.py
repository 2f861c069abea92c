"""Evaluating CasADi functions over many samples without a Python loop per sample.

Two evaluators share one interface, ``evaluate(name, inputs, n_samples) -> outputs``:

- :class:`CompiledLibrary` generates C for a set of CasADi functions, adds a small batch loop per
  function, compiles it with the system C compiler into a shared library cached on disk by the
  hash of its source (:mod:`identification.toolchain`), and calls it through ctypes on numpy
  buffers (preallocated outputs). This is the fast path: CasADi's Python boundary, not the
  arithmetic, dominates vectorized evaluation.
- :class:`MappedFunctions` evaluates with CasADi's ``Function.map`` (no compiler needed).

Every input is either batched, shape ``(N, size)``, or shared by all samples, shape ``(size,)``.
Every output comes back as ``(N, size)`` in CasADi's column-major order of the output matrix.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from filters.errors import DimensionError, ToolchainError
from identification.toolchain import (
    build_library,
    library_path,
)

_BATCH_TEMPLATE = """
CASADI_SYMBOL_EXPORT int {name}_batch(casadi_int n_samples, const casadi_real** inputs,
                                      const casadi_int* in_strides, casadi_real** outputs,
                                      const casadi_int* out_strides) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, k;
  int status = 0;
  {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg + 1));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res + 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  if (!arg || !res || !iw || !w) status = -1;
  for (k = 0; k < n_samples && status == 0; ++k) {{
    for (i = 0; i < {n_in}; ++i) arg[i] = inputs[i] + k * in_strides[i];
    for (i = 0; i < {n_out}; ++i) res[i] = outputs[i] + k * out_strides[i];
    if ({name}(arg, res, iw, w, 0)) status = (int)(k + 1);
  }}
  free(arg); free(res); free(iw); free(w);
  return status;
}}
"""


def _check_inputs(function: ca.Function, inputs: Sequence[np.ndarray], n_samples: int):
    arrays = []
    for index, array in enumerate(inputs):
        size = function.size1_in(index) * function.size2_in(index)
        array = np.ascontiguousarray(array, dtype=float)
        if array.shape not in ((n_samples, size), (size,)):
            raise DimensionError(
                f"{function.name()} input {function.name_in(index)}: shape {array.shape}, "
                f"expected ({n_samples}, {size}) or ({size},)"
            )
        arrays.append(array)
    return arrays


def _output_arrays(function: ca.Function, n_samples: int, given) -> list[np.ndarray]:
    """New output arrays, or the given ones once checked (C-contiguous float64, right shape)."""
    shapes = [
        (n_samples, function.size1_out(i) * function.size2_out(i)) for i in range(function.n_out())
    ]
    if given is None:
        return [np.empty(shape) for shape in shapes]
    given = list(given)
    for index, (array, shape) in enumerate(zip(given, shapes, strict=True)):
        if array.shape != shape or array.dtype != float or not array.flags.c_contiguous:
            raise DimensionError(
                f"{function.name()} output {function.name_out(index)}: {array.shape} "
                f"{array.dtype}, expected C-contiguous float64 {shape}"
            )
        if not array.flags.writeable:
            raise DimensionError(f"{function.name()} output {function.name_out(index)}: read-only")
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
            When an input or a given output has another shape.
        """
        function = self._functions[name]
        arrays = _check_inputs(function, inputs, n_samples)
        given = None if outputs is None else _output_arrays(function, n_samples, outputs)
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
        parts = ["#include <stdlib.h>\n", generator.dump()]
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
            When an input or a given output has another shape.
        ToolchainError
            When no C compiler is found, compilation fails, or the function fails at a sample.
        """
        function = self._functions[name]
        arrays = _check_inputs(function, inputs, n_samples)
        outputs = _output_arrays(function, n_samples, outputs)
        in_pointers = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        in_strides = (ctypes.c_longlong * len(arrays))(
            *[a.shape[1] if a.ndim == 2 else 0 for a in arrays]
        )
        out_pointers = (ctypes.c_void_p * len(outputs))(*[o.ctypes.data for o in outputs])
        out_strides = (ctypes.c_longlong * len(outputs))(*[o.shape[1] for o in outputs])
        status = self._entry_point(name)(
            n_samples, in_pointers, in_strides, out_pointers, out_strides
        )
        if status != 0:
            raise ToolchainError(f"compiled {name} failed at sample {status - 1}")
        return outputs
