"""Example controller plugins: see docs/bring-your-own-controller.md."""
