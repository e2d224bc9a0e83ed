"""The example package is built beside the project, not into its workspace (see
docs/bring-your-own-controller.md): its unit tests import it from its source."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
