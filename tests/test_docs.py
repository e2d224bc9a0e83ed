"""The docs do what they say: every shell and Python block of README.md and docs/*.md runs
(at a small size where a marker says so), every campaign config they show loads, every
relative link and anchor leads somewhere, and docs/nodes.md's tables are the code's.

A block is skipped only with its reason, in an HTML comment on the line before it:
``<!-- skip: REASON -->``. ``<!-- small: "A" -> "B"; "C" -> "D" -->`` runs the block with
each A replaced by its B, and each A must be in the block (a renamed flag fails).

The blocks of a page run in order, in a scratch directory holding a link to each of the
repository's top-level entries (so ``src/...`` and ``ros2_ws/setup.bash`` resolve, and
what a block writes lands in the scratch directory), in this process's environment (the
sourced workspace) on a ROS_DOMAIN_ID claimed for the page.
"""
from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_bringup.graph.domains import claimed_domain_id

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL, PYTHON, YAML = ("sh", "bash", "shell"), ("python", "py"), ("yaml", "yml")
#: A hang guard, not a measurement: the slowest block (a colcon build of the examples,
#: a campaign through DDS) takes well under a minute on an idle machine.
BLOCK_TIMEOUT = 900.0
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*(?P<kind>skip|small):(?P<text>.*?)-->\s*$")
SWAP = re.compile(r'"((?:[^"\\]|\\.)*)"\s*->\s*"((?:[^"\\]|\\.)*)"')


@dataclass
class Block:
    page: Path
    line: int                   # of the opening fence, from 1
    lang: str
    code: str
    skip: str | None = None     # the reason, when marked skip
    small: tuple[tuple[str, str], ...] = ()

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    def runnable_code(self) -> str:
        code = self.code
        for old, new in self.small:
            assert old in code, f"{self.where}: 'small' replaces {old!r}, not in the block"
            code = code.replace(old, new)
        return code


def blocks(page: Path) -> list[Block]:
    """Every fenced block of ``page``, with the marker on the line before it, if any."""
    lines = page.read_text().splitlines()
    found, i = [], 0
    while i < len(lines):
        opening = FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        indent, start = len(opening["indent"]), i
        body = []
        i += 1
        while i < len(lines) and lines[i].strip() != "```":
            body.append(lines[i][indent:] if lines[i][:indent].strip() == "" else lines[i])
            i += 1
        block = Block(page, start + 1, opening["lang"].lower(), "\n".join(body) + "\n")
        before = next((lines[j] for j in range(start - 1, -1, -1) if lines[j].strip()), "")
        marker = MARKER.match(before)
        if marker and marker["kind"] == "skip":
            block.skip = marker["text"].strip()
            assert block.skip, f"{block.where}: a skip marker needs its reason"
        elif marker:
            block.small = tuple(SWAP.findall(marker["text"]))
            assert block.small, f"{block.where}: a small marker needs '\"A\" -> \"B\"' pairs"
        found.append(block)
        i += 1
    return found


def executed(block: Block) -> bool:
    return block.skip is None and block.lang in SHELL + PYTHON


def scratch(tmp_path: Path) -> Path:
    """A directory that looks like the repository's root to a block."""
    for entry in ROOT.iterdir():
        if entry.name not in (".git", "results", "runs"):
            (tmp_path / entry.name).symlink_to(entry)
    return tmp_path


def run(block: Block, cwd: Path, domain_id: int) -> None:
    """The block in its own process group (stopped whole on a timeout), from ``cwd``."""
    code = block.runnable_code()
    if block.lang in SHELL:
        argv = ["bash", "-e", "-o", "pipefail", "-c", f"cd {shlex.quote(str(cwd))}\n{code}"]
    else:
        argv = ["bash", "-c", 'cd "$0" && exec "$1" -c "$2"', str(cwd), sys.executable, code]
    env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "MPLBACKEND": "Agg"}
    result = processes.run(argv, BLOCK_TIMEOUT, env=env)
    assert result.returncode == 0, (
        f"{block.where}: the {block.lang} block exited {result.returncode}\n--- block\n{code}"
        f"--- stdout\n{result.stdout[-4000:]}\n--- stderr\n{result.stderr[-4000:]}")


def page_id(page: Path) -> str:
    return str(page.relative_to(ROOT))


@pytest.mark.parametrize("page", [p for p in PAGES if any(map(executed, blocks(p)))],
                         ids=page_id)
def test_the_pages_blocks_run(page, tmp_path):
    todo = [block for block in blocks(page) if executed(block)]
    cwd = scratch(tmp_path)
    with claimed_domain_id() as domain_id:
        for block in todo:
            run(block, cwd, domain_id)


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_the_campaign_configs_the_pages_show_load(page, tmp_path):
    for block in blocks(page):
        if block.lang not in YAML or block.skip is not None:
            continue
        config = yaml.safe_load(block.code)
        if isinstance(config, dict) and "conditions" in config:
            path = tmp_path / f"line{block.line}.yaml"
            path.write_text(block.code)
            load_campaign(path)  # a ConfigError names the line and key


def test_every_block_is_run_or_says_why_not():
    """Shell and Python blocks run unless skipped with a reason; the skips stay few."""
    every = [block for page in PAGES for block in blocks(page)]
    runnable = [b for b in every if b.lang in SHELL + PYTHON]
    skipped = [b for b in runnable if b.skip is not None]
    assert all(b.skip for b in skipped)
    assert len(skipped) < len(runnable) / 2, [b.where for b in skipped]
    unlabelled = [b.where for b in every if b.lang == "" and re.search(
        r"^\s*(ros2|python3?|make|source|colcon) ", b.code, re.M)]
    assert not unlabelled, f"commands in blocks with no language (not run): {unlabelled}"


# --- links ------------------------------------------------------------------------------
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
ANCHOR = re.compile(r"<a\s+(?:id|name)=\"([^\"]+)\"")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def prose(text: str) -> str:
    """``text`` without fenced blocks and inline code, where nothing is a link."""
    text = re.sub(r"^( *)```.*?^\1```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: the text of its Markdown, lower case, punctuation
    other than '-' and '_' dropped, spaces as '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # a link: its text
    parts = text.split("`")  # HTML outside code spans is markup; inside, it is text
    text = "".join(part if i % 2 else re.sub(r"<[^>]+>", "", part)
                   for i, part in enumerate(parts)).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    found = set(ANCHOR.findall(page.read_text()))
    text = re.sub(r"^( *)```.*?^\1```", "", page.read_text(), flags=re.S | re.M)
    for line in text.splitlines():
        heading = HEADING.match(line)
        if heading:
            base = slug(heading[2])
            found.add(base if base not in seen else f"{base}-{seen[base]}")
            seen[base] = seen.get(base, 0) + 1
    return found


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_every_relative_link_leads_to_a_file_and_an_anchor_that_exist(page):
    broken = []
    for target in LINK.findall(prose(page.read_text())):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, mailto:, ...
            continue
        path, _, anchor = target.partition("#")
        destination = (page.parent / path).resolve() if path else page
        if not destination.exists():
            broken.append(f"{target}: no such file")
        elif anchor and destination.suffix == ".md" and anchor not in anchors(destination):
            broken.append(f"{target}: no heading or anchor '{anchor}' in {destination.name}")
    assert not broken, f"{page_id(page)}: " + "; ".join(broken)


def test_slugs_are_githubs():
    assert slug("The controllers: `ros2 run c130_ftc_controllers <name>`") == \
        "the-controllers-ros2-run-c130_ftc_controllers-name"
    assert slug("How a campaign's cost grows") == "how-a-campaigns-cost-grows"
    assert slug("On a cluster: `--executor ray`") == "on-a-cluster---executor-ray"


# --- the generated page -----------------------------------------------------------------
def nodes_page():
    spec = importlib.util.spec_from_file_location("nodes_page", ROOT / "tools" / "nodes_page.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_nodes_page_is_generated_from_the_parameter_tables():
    page = ROOT / "docs" / "nodes.md"
    text = page.read_text()
    assert nodes_page().render(text) == text, \
        "docs/nodes.md is stale: run python tools/nodes_page.py (in the sourced workspace)"


def test_the_nodes_page_has_a_row_for_every_parameter_every_node_declares():
    from c130_ftc_controllers import registry
    module = nodes_page()
    text = (ROOT / "docs" / "nodes.md").read_text()
    for name in module.TABLES:
        assert f"<!-- BEGIN generated: {name} -->" in text
    for kind in registry.BUILT_IN:
        for param in registry.parameters(kind):
            assert f"| `{param.name}` |" in text, (kind, param.name)


def test_the_nodes_page_check_fails_on_a_stale_page(tmp_path):
    stale = tmp_path / "nodes.md"
    stale.write_text((ROOT / "docs" / "nodes.md").read_text().replace(
        "| `dt` | `1.0` |", "| `dt` | `2.0` |", 1))
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "nodes_page.py"), "--check",
                             "--page", str(stale)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and "run python tools/nodes_page.py" in result.stderr


# --- names ------------------------------------------------------------------------------
PACKAGES = ("c130_fuel_sim", "c130_ftc_controllers", "c130_bringup")
DOTTED = re.compile(r"`([a-z_][a-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\([^`]*\))?`")
NOT_NAMES = ("py", "md", "yaml", "json", "npz", "mcap", "csv", "png", "controllers")


def test_every_module_and_attribute_the_docs_name_exists():
    """`closed_loop.run_in_env`, `c130_fuel_sim.limit`, `graph.Graph.switch`...: a name the
    docs give in code, in one of our modules, resolves (a renamed function then fails
    here, not in a reader's hands). A name may start at a package, or at any module or
    room of one by its own name (`in_process.simulate_trial`, `bags.trials`)."""
    modules: dict[str, list[str]] = {}
    for package in PACKAGES:
        for info in pkgutil.walk_packages(importlib.import_module(package).__path__,
                                          f"{package}."):
            modules.setdefault(info.name.rsplit(".", 1)[1], []).append(info.name)
    missing = []
    for page in PAGES:
        for name in sorted(set(DOTTED.findall(page.read_text()))):
            head, *rest = name.split(".")
            if rest[-1] in NOT_NAMES or (head not in PACKAGES and head not in modules):
                continue
            if not any(_resolves(module, list(rest)) for module in
                       ([head] if head in PACKAGES else modules[head])):
                missing.append(f"{page_id(page)}: {name}")
    assert not missing, missing


PY_FILE = re.compile(r"`((?:[\w.-]+/)*[\w-]+\.py)`")
#: Files the docs have the reader write.
WRITTEN_BY_THE_READER = ("my_node.py",)


def test_every_python_file_the_docs_name_exists():
    """`bags/reader.py`, `tests/test_campaign.py`: a path resolves from the repository's
    root, a bare file name is one of the repository's files (a moved module fails here)."""
    ours = {path.name for path in ROOT.rglob("*.py") if not {"ros2_ws", ".venv"} & set(path.parts)}
    missing = [f"{page_id(page)}: {name}" for page in PAGES
               for name in sorted(set(PY_FILE.findall(page.read_text())))
               if name not in WRITTEN_BY_THE_READER
               and not ((ROOT / name).is_file() or ("/" not in name and name in ours)
                       or any(ROOT.glob(f"src/*/*/{name}")) or any(ROOT.glob(f"src/*/{name}")))]
    assert not missing, missing


def _resolves(module: str, rest: list[str]) -> bool:
    """Whether ``rest`` names something in ``module``: the longest prefix that is a
    module, then attributes."""
    while rest:
        try:
            importlib.import_module(f"{module}.{rest[0]}")
        except ImportError:
            break
        module = f"{module}.{rest.pop(0)}"
    found = importlib.import_module(module)
    for attribute in rest:
        found = getattr(found, attribute, None)
    return found is not None
