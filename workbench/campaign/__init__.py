"""Campaigns: many independent study runs, their executors and result store."""
