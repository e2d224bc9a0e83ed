"""The live view: a Foxglove WebSocket server and a page in the browser (``server``, no
ROS), fed by the live node from DDS (``node``) or by ``cli.replay`` from a bag; ``client``
is a Foxglove client for scripts, tests and the bench. It imports ``bags`` (the codec and
the definitions); ``graph`` and ``cli`` start it."""
