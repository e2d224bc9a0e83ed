"""Running a campaign: the runner (``runner``: kept or run, ``jobs`` at a time, and
``campaign.json``), the in-process transport (``in_process``: the graph's own stream,
written through the recorder's sink), the Ray executor, the progress line and the
``campaign`` command (``main``). It imports ``graph``, ``experiment`` and ``bags``."""
