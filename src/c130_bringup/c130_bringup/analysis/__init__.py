"""Evaluating a campaign from its bags: trials.csv, summary.csv, the figures and the
report. It imports ``bags`` and ``experiment``; nothing imports it but ``live`` (which
starts ``best_achievable`` as a process of its own)."""
