"""The report of an evaluated campaign: ``report.md`` and its figures, rendered from an
``analysis.evaluation.Evaluation`` and computing nothing of its own.

``document.write`` writes the report from the sections (``paper``, ``beyond``,
``faults``, ``diagnosis``, ``scoreboard``: one module each), which write with ``tables``
and draw with ``figures`` (matplotlib ``Figure`` objects, no pyplot). Only ``analysis.evaluate``
imports it; it imports the rest of ``analysis`` but ``evaluate``, and nothing else of
c130_bringup.
"""
