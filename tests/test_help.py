"""Every command-line tool says what it does: ``--help`` of each package's executables (a
node prints what it does and its parameters, and does not start), of our ``ros2`` and its
verbs, of the examples' trainer and of every bench opens with a description that is a
whole sentence (a docstring's first line had cut one off: "... serving its")."""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from c130_bringup.bags.writer import RECORDER
from c130_bringup.cli import COMMANDS
from c130_bringup.graph import processes
from c130_bringup.live import server
from c130_fuel_sim import parameters
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR
from c130_ftc_controllers.prognoser import PROGNOSER

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("c130_fuel_sim", "c130_ftc_controllers", "c130_bringup")


def console_scripts(package: str) -> list[str]:
    setup = (ROOT / "src" / package / "setup.py").read_text()
    scripts = re.search(r'"console_scripts":\s*\[(.*?)\]', setup, re.S)[1]
    return re.findall(r'"(\w+)\s*=', scripts)


def verbs(command: str) -> list[str]:
    module = __import__(f"c130_bringup.cli.{command}", fromlist=["VERBS"])
    return list(module.VERBS)


TOOLS = ([["ros2", "run", package, exe] for package in PACKAGES
          for exe in console_scripts(package)]
         + [["ros2", "run", "c130_ftc_controllers", "controller", "mpc"],
            ["ros2"], ["ros2", "run"]]
         + [["ros2", command] for command in COMMANDS if command != "run"]
         + [["ros2", command, verb] for command in COMMANDS if command != "run"
            for verb in verbs(command)]
         + [[sys.executable, "-m", "c130_example_controllers.train"],
            [sys.executable, str(ROOT / "tools" / "nodes_page.py")]]
         + [[sys.executable, str(path)] for path in sorted((ROOT / "bench").glob("*.py"))])
NODES = {"plant", "fault_injector", "recorder", "live", "estimator", "diagnoser", "prognoser",
         *registry.BUILT_IN}


def tool_id(argv: list[str]) -> str:
    return " ".join(Path(a).name if a.startswith("/") else a for a in argv)


def description(help_text: str) -> str:
    """The first paragraph after the usage, on one line."""
    paragraphs = [p for p in help_text.strip().split("\n\n") if p.strip()]
    assert paragraphs and paragraphs[0].startswith("usage:"), help_text
    assert len(paragraphs) > 1, f"no description after the usage:\n{help_text}"
    return " ".join(paragraphs[1].split())


#: The examples' package importable without building it.
EXAMPLES_ENV = {"PYTHONPATH": os.pathsep.join([str(ROOT / "examples" / "c130_example_controllers"),
                                              os.environ.get("PYTHONPATH", "")])}


@pytest.mark.parametrize("argv", TOOLS, ids=tool_id)
def test_help_says_in_a_sentence_what_the_tool_does(argv):
    result = processes.run([*argv, "--help"], 120, env=EXAMPLES_ENV)  # a started node hangs
    assert result.returncode == 0, result.stdout + result.stderr
    said = description(result.stdout)
    assert re.match(r"[A-Za-z`]", said) and said.endswith("."), \
        f"{tool_id(argv)} --help does not open with a sentence: {said!r}"
    assert len(said.split()) >= 5, said


@pytest.mark.parametrize("node", sorted(NODES))
def test_a_nodes_help_lists_its_parameters_from_its_table(node):
    package = next(p for p in PACKAGES if node in console_scripts(p))
    result = processes.run(["ros2", "run", package, node, "--help"], 120)
    assert result.returncode == 0, result.stderr
    tables = {"plant": parameters.PLANT, "fault_injector": parameters.FAULT_INJECTOR,
              "estimator": ESTIMATOR, "diagnoser": DIAGNOSER, "prognoser": PROGNOSER,
              "recorder": RECORDER,
              "live": server.PARAMETERS}
    table = tables[node] if node in tables else registry.parameters(node)
    for param in table:
        assert f"  {param.name} = " in result.stdout, (node, param.name)
    assert "parameters" in result.stdout


def test_the_trainers_help_gives_each_options_default():
    result = processes.run([sys.executable, "-m", "c130_example_controllers.train", "--help"],
                           120, env=EXAMPLES_ENV)
    options = " ".join(result.stdout.split("options:")[1].split())
    for flag, default in (("--generations GENERATIONS", "30"), ("--population POPULATION", "40"),
                          ("--elite ELITE", "8"), ("--noise NOISE", "0.0"), ("--seed SEED", "0")):
        said = options.split(flag, 1)[1].split(" --", 1)[0]
        assert said.endswith(f"(default: {default})"), (flag, said)
    assert "--out OUT the .npz to write --generations" in options   # it has none
