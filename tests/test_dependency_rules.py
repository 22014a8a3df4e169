"""docs/architecture.md's dependency rules hold for every module (an arrow is an import):
never ``kinematics``, ``touch``, ``robot`` or ``study`` importing ``server``; never ``touch``
importing ``control``, ``kinematics`` or ``robot`` (not even through ``mtrc.config``); nothing
outside the bridges importing a bridge except the backend registry."""

from __future__ import annotations

import ast
import graphlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import mtrc

PACKAGE = Path(mtrc.__file__).resolve().parent
BRIDGES = "mtrc.robot.bridges"
FORBIDDEN = {
    "kinematics": ("mtrc.server",),
    "touch": ("mtrc.server", "mtrc.control", "mtrc.kinematics", "mtrc.robot"),
    "robot": ("mtrc.server",),
    "study": ("mtrc.server",),
}
"""For each subpackage, the packages it must never import."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> Iterator[str]:
    """Every module ``path`` imports, at the top or inside a function (absolute names)."""
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path.parent)
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            yield base
            yield from (f"{base}.{alias.name}" for alias in node.names)


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_no_module_imports_what_design_md_forbids() -> None:
    """An AST scan of every module (lazy imports in functions included)."""
    broken = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path)
        subpackage = module.split(".")[1] if module.count(".") else ""
        for name in _imports(path):
            if not _within(name, "mtrc"):
                continue
            if any(_within(name, banned) for banned in FORBIDDEN.get(subpackage, ())):
                broken.append(f"{module} imports {name}")
            registry = _within(name, f"{BRIDGES}.registry")
            bridge = _within(name, BRIDGES) and name != BRIDGES and not registry
            if bridge and not _within(module, BRIDGES):
                broken.append(f"{module} imports the bridge module {name}")
    assert broken == []


def test_importing_touch_loads_no_robot_control_kinematics_or_server_code() -> None:
    """The gesture parser, the wire models and the touch log load none of the other layers,
    the configuration they read included."""
    code = (
        "import sys, mtrc.touch.parser, mtrc.touch.protocol, mtrc.touch.log, mtrc.config\n"
        "print(sorted(m for m in sys.modules if m.split('.')[:2] in "
        "(['mtrc', 'robot'], ['mtrc', 'control'], ['mtrc', 'kinematics'], ['mtrc', 'server'])))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert out.stdout.strip() == "[]"


def test_no_two_modules_import_each_other() -> None:
    """The modules' imports (lazy ones included; package ``__init__`` files aside) form no
    loop, such as the one ``bench/pipeline.py`` and ``bench/pipeline_load.py`` once hid in
    function bodies."""
    paths = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
    modules = {name for name, path in paths.items() if path.name != "__init__.py"}
    graph: dict[str, set[str]] = {}
    for module in modules:
        graph[module] = set()
        for imported in _imports(paths[module]):
            name = imported
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name and name != module:
                graph[module].add(name)
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as error:
        raise AssertionError(f"an import loop: {' -> '.join(error.args[1])}") from None
