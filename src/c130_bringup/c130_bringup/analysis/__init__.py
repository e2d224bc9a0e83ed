"""Evaluating a campaign from its bags: ``trials.csv``, ``summary.csv``, the figures and
``report.md``, in four steps that each live in their own modules.

1. Read: ``reading`` turns each condition's bags into records (``results``:
   ``EvaluatedCondition`` with its ``TrialRecord``s).
2. Summarise: ``summary`` makes the rows of the two CSV files.
3. Compute: ``evaluation`` computes every number the report shows, one module per
   section (``paper``, ``beyond``, ``faults``, ``diagnosis``) over shared parts
   (``sweeps``, ``limits``: the limit no controller can beat, ``comparisons``: paired and
   unpaired differences, ``trade_off``: the diagnoser replayed, ``labels``).
4. Render: ``report`` writes ``report.md`` and draws the figures from that, computing
   nothing.

``evaluate`` (``ros2 run c130_bringup evaluate``) runs the four; ``best_achievable``
prints the limit. What may import what: each step imports only the steps before it
(``report`` is imported by ``evaluate`` alone), and nothing outside ``analysis`` imports
it (``live`` starts ``best_achievable`` as a process of its own). It reads ``bags`` and
``experiment`` and no other room of c130_bringup, and needs no ROS.
"""
