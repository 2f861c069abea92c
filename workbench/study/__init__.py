"""The paper's study: its configuration, runs, comparison, findings and main job."""
