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
- :mod:`filters.lazy`: a package's public names imported on first use (PEP 562).
"""

from __future__ import annotations

from filters.lazy import lazy_exports

_EXPORTS = {
    "ClosedFormGains": "filters.noise",
    "DEFAULT_OMEGA_C": "filters.schemes",
    "DEFAULT_TS": "filters.schemes",
    "DerivativeBounds": "filters.bounds",
    "DiscreteFilter": "filters.discrete",
    "FilterStepper": "filters.streaming",
    "FilteredDerivativeCoefficients": "filters.schemes",
    "FrequencyResponse": "filters.frequency",
    "InitialState": "filters.application",
    "NoiseGains": "filters.noise",
    "ResponseKind": "filters.bounds",
    "SchemeName": "filters.schemes",
    "acceleration_from_position": "filters.application",
    "apply_filter": "filters.application",
    "approximation_error_gains": "filters.bounds",
    "backward_difference": "filters.schemes",
    "closed_form_gains": "filters.noise",
    "continuous_from_discrete": "filters.continuous",
    "continuous_response": "filters.continuous",
    "derivative_bounds": "filters.bounds",
    "discrete_response": "filters.continuous",
    "equivalent_sinusoid": "filters.bounds",
    "filter_by_name": "filters.schemes",
    "filter_from_config": "filters.schemes",
    "filtered_derivative": "filters.schemes",
    "filtered_derivative_coefficients": "filters.schemes",
    "fourth_order_backward_difference": "filters.schemes",
    "frequency_response": "filters.frequency",
    "impulse_response": "filters.noise",
    "impulse_response_energy": "filters.noise",
    "load_filter_config": "filters.config",
    "noise_gain_table": "filters.noise",
    "noise_gains": "filters.noise",
    "quantization_variance": "filters.noise",
    "state_space": "filters.discrete",
    "transfer_function_response": "filters.continuous",
    "user_filter": "filters.schemes",
    "velocity_from_position": "filters.application",
    "warped_pulsation": "filters.continuous",
}
"""Public name → the module that defines it, imported on first use (PEP 562): importing
``filters`` (or ``filters.errors``) stays cheap, python-control and scipy.signal load only
when a filter is analysed."""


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


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
