"""Benchmarks: commands that print measured figures (``workbench bench …``)."""
