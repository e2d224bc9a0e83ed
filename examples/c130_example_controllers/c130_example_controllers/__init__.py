"""Example controller plugins: see README, "Bring your own controller"."""
