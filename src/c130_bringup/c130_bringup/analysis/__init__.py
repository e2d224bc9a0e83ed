"""Evaluating a campaign from its bags: trials.csv, summary.csv, the figures and
the report."""
