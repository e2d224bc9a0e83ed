"""The project's version as a campaign records it: what a kept result was computed by.

Package versions say little while a project is developed between releases, so the
version also carries the git revision of the checkout the packages were built from
(marked ``-dirty`` when it had uncommitted changes) and a digest of the installed
Python sources themselves, which changes whenever the code that ran does.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import platform
import subprocess
from pathlib import Path

import numpy as np

PACKAGES = ("c130_fuel_sim", "c130_ftc_controllers", "c130_bringup")


def _source_digest() -> str:
    digest = hashlib.sha256()
    for package in PACKAGES:
        init = importlib.import_module(package).__file__
        assert init is not None  # each is a regular package, with an __init__.py
        root = Path(init).parent
        # the code and the data it ships (a trained controller's weights)
        for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".npz")):
            digest.update(f"{package}/{path.relative_to(root)}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _git_revision() -> str | None:
    """The revision of the checkout this file was built from, if it is in one."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["git", "-C", str(here), *args], capture_output=True, text=True,
                              timeout=10)
    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return None
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return head.stdout.strip() + ("-dirty" if dirty else "")


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def project_version() -> dict:
    return {"packages": {name: _version(name) for name in PACKAGES},
            "numpy": np.__version__, "numba": _version("numba"),  # compiles the kernels
            "python": platform.python_version(),
            "git": _git_revision(), "source_sha256": _source_digest()}
