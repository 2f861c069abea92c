"""Impact-detection workbench: the application layer (configs, residuals, envelopes, CLI)."""

__version__ = "0.1.0"
