"""What a campaign plans and records, without ROS: its config file (``config``), its
conditions (``conditions``), what a condition's results depend on (``identity``, with the
project's version), and the record of each trial it ran (``records``). It imports no
other room (only the packages' cores: the parameter tables, the controllers' registry);
``graph``, ``campaign`` and ``analysis`` import it."""
