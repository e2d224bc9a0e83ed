"""Running a campaign: the runner, the transports (the DDS graph, in-process) and
the executors (this machine, Ray)."""
