"""The identification pipeline and its configuration."""
