"""Rendering of results (tables and arrays) into figures and an HTML report."""
