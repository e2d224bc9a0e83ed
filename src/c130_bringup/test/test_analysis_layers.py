"""analysis in its layers (read, summarise, compute, render), read from the source: every
import counted, those inside functions too."""
import ast
from pathlib import Path

import c130_bringup

PACKAGE = Path(c130_bringup.__file__).parent
ANALYSIS = "c130_bringup.analysis"
REPORT = "c130_bringup.analysis.report"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, known: set[str]) -> set[str]:
    """The modules ``path`` imports: ``from a import b`` is ``a.b`` where that is a
    module, else ``a``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            named = {f"{node.module}.{alias.name}" for alias in node.names} & known
            found |= named or {node.module}
    return found


def graph() -> dict[str, set[str]]:
    paths = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    return {name: imports_of(path, set(paths)) for name, path in paths.items()}


def inside(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def with_packages(names: set[str]) -> set[str]:
    """``names`` and the packages above each, whose ``__init__`` runs first."""
    return names | {".".join(name.split(".")[:k]) for name in names
                    for k in range(1, name.count(".") + 1)}


def test_no_module_of_analysis_imports_one_that_imports_it():
    edges = {name: {t for t in with_packages(targets) if inside(t, ANALYSIS) and t != name}
             for name, targets in graph().items() if inside(name, ANALYSIS)}
    done: set[str] = set()

    def visit(name: str, path: tuple[str, ...]) -> None:
        assert name not in path, f"import circle: {' -> '.join(path + (name,))}"
        if name in done:
            return
        for target in edges.get(name, ()):
            visit(target, path + (name,))
        done.add(name)

    for name in edges:
        visit(name, ())


def test_the_report_renders_and_only_evaluate_asks_it_to():
    modules = graph()
    for name, targets in modules.items():
        if any(inside(t, REPORT) for t in targets) and not inside(name, REPORT):
            assert name == f"{ANALYSIS}.evaluate", f"{name} imports the report"
        if inside(name, ANALYSIS) and not inside(name, REPORT) \
                and name != f"{ANALYSIS}.evaluate":
            assert not any(inside(t, "matplotlib") for t in targets), \
                f"{name} computes, yet imports matplotlib"
        if inside(name, REPORT):
            others = {t for t in targets if inside(t, "c130_bringup")
                      and not inside(t, ANALYSIS)}
            assert not others, f"{name} renders, yet imports {others}"


def test_analysis_reads_the_bags_and_experiment_rooms_and_they_do_not_import_it():
    modules = graph()
    read = {t for name, targets in modules.items() if inside(name, ANALYSIS)
            for t in targets if inside(t, "c130_bringup") and not inside(t, ANALYSIS)}
    assert all(inside(t, "c130_bringup.bags") or inside(t, "c130_bringup.experiment")
               for t in read), read
    for name, targets in modules.items():
        if inside(name, "c130_bringup.bags") or inside(name, "c130_bringup.experiment"):
            assert not any(inside(t, ANALYSIS) for t in targets), f"{name} imports analysis"
