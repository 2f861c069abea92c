"""Numerical differentiation filters and their analysis (paper Sections II-C and III-C-b).

A leaf of the project's layers: imports no other package of the project.

- :mod:`filters.discrete`: the filter record G(z), its powers and state space;
  :mod:`filters.application`: its causal batch application.
- :mod:`filters.streaming`: the same application sample by sample, with kept state.
- :mod:`filters.schemes`: D1 (11), D2 (12), the backward difference, user filters, configs.
- :mod:`filters.continuous`: bilinear equivalents H(s) and frequency responses.
- :mod:`filters.frequency`: responses of s, H and G side by side (Fig. 1).
- :mod:`filters.noise`: noise-variance gains (24), (25), Table I, quantization noise.
- :mod:`filters.bounds`: derivative-approximation bounds A_d, A_dd and totals.
- :mod:`filters.config`: user filters from a TOML file.
"""

from filters.application import (
    InitialState,
    acceleration_from_position,
    apply_filter,
    velocity_from_position,
)
from filters.bounds import (
    DerivativeBounds,
    ResponseKind,
    approximation_error_gains,
    derivative_bounds,
    equivalent_sinusoid,
)
from filters.config import load_filter_config
from filters.continuous import (
    continuous_from_discrete,
    continuous_response,
    discrete_response,
    transfer_function_response,
    warped_pulsation,
)
from filters.discrete import DiscreteFilter, state_space
from filters.frequency import FrequencyResponse, frequency_response
from filters.noise import (
    ClosedFormGains,
    NoiseGains,
    closed_form_gains,
    impulse_response,
    impulse_response_energy,
    noise_gain_table,
    noise_gains,
    quantization_variance,
)
from filters.schemes import (
    DEFAULT_OMEGA_C,
    DEFAULT_TS,
    FilteredDerivativeCoefficients,
    SchemeName,
    backward_difference,
    filter_by_name,
    filter_from_config,
    filtered_derivative,
    filtered_derivative_coefficients,
    fourth_order_backward_difference,
    user_filter,
)
from filters.streaming import FilterStepper

__all__ = [
    "DEFAULT_OMEGA_C",
    "DEFAULT_TS",
    "ClosedFormGains",
    "DerivativeBounds",
    "DiscreteFilter",
    "FilterStepper",
    "FilteredDerivativeCoefficients",
    "FrequencyResponse",
    "InitialState",
    "NoiseGains",
    "ResponseKind",
    "SchemeName",
    "acceleration_from_position",
    "apply_filter",
    "approximation_error_gains",
    "backward_difference",
    "closed_form_gains",
    "continuous_from_discrete",
    "continuous_response",
    "derivative_bounds",
    "discrete_response",
    "equivalent_sinusoid",
    "filter_by_name",
    "filter_from_config",
    "filtered_derivative",
    "filtered_derivative_coefficients",
    "fourth_order_backward_difference",
    "frequency_response",
    "impulse_response",
    "impulse_response_energy",
    "load_filter_config",
    "noise_gain_table",
    "noise_gains",
    "quantization_variance",
    "state_space",
    "transfer_function_response",
    "user_filter",
    "velocity_from_position",
    "warped_pulsation",
]
