"""Detectors and their uncertainty envelopes: residuals, observer, verdicts, coverage."""
