"""Bringing up the C-130 graph: processes started through `ros2 run`, and the tools
that run trials over it."""
