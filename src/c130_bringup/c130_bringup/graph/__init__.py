"""A condition's ROS graph: processes started through ``ros2 run`` (``processes``,
``launcher``), each on a domain of its own (``domains``), what a graph is made of
(``roles``), waiting for its nodes (``readiness``), the trial client that runs trials
over DDS (``trial_client``), the graph that heals and serves condition after condition
(``graph``), and ``bringup``: one trial of one controller. It imports ``experiment``,
``bags`` and ``live``; ``campaign`` and ``cli`` import it."""
