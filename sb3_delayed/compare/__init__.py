"""Comparing algorithms on any environment: arms x envs x seeds, resumable, with a report."""
