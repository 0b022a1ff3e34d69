"""package.xml and setup.py tell the truth about what each package imports."""

from __future__ import annotations

import ast
import functools
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"

# Layer order: a package may import only packages before it in this list.
LAYERS = [
    "twomass_common",
    "twomass_bags",
    "twomass_plant",
    "twomass_control",
    "twomass_estimators",
    "twomass_sim",
    "twomass_nodes",
    "twomass_bringup",
    "twomass_cli",
    "twomass_testing",
]

# Import name -> (rosdep key for package.xml, distribution name for install_requires).
# ROS packages come from the ros-jazzy-* wheels in requirements.txt, so setup.py does
# not list them (None).
THIRD_PARTY: dict[str, tuple[str, str | None]] = {
    "numpy": ("python3-numpy", "numpy"),
    "yaml": ("python3-yaml", "PyYAML"),
    "scipy": ("python3-scipy", "scipy"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "tqdm": ("python3-tqdm", "tqdm"),
    "torch": ("python3-torch", "torch"),
    "distributed": ("python3-distributed", "distributed"),
    "dask": ("python3-dask", "dask"),
    "filterpy": ("python3-filterpy-pip", "filterpy"),
    "rosbags": ("python3-rosbags-pip", "rosbags"),
    "mcap": ("python3-mcap-pip", "mcap"),
    "zstandard": ("python3-zstandard", "zstandard"),
    "lz4": ("python3-lz4", "lz4"),
    "foxglove": ("python3-foxglove-sdk-pip", "foxglove-sdk"),
    "pytest": ("python3-pytest", "pytest"),
    "setproctitle": ("python3-setproctitle", "setproctitle"),
    **{name: (name, None) for name in (
        "rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "rosgraph_msgs",
        "rcl_interfaces", "std_srvs", "lifecycle_msgs", "builtin_interfaces")},
}

# The message packages of the topic contract (docs/topics.md). The recorder, the player
# and ``twomass topic`` load a topic's message class from its type name at run time.
CONTRACT_MESSAGES = ("diagnostic_msgs", "rosgraph_msgs", "sensor_msgs", "std_msgs")

# Modules that call importlib.import_module with a computed name -> what they load. A
# call whose argument is a first-party module named by a string literal in the same
# file (the CLI's subcommands) needs no entry.
DYNAMIC_IMPORTS: dict[str, tuple[str, ...]] = {
    "twomass_nodes.recorder": CONTRACT_MESSAGES,
    "twomass_cli.cmd_topics": CONTRACT_MESSAGES,
}


@dataclass(frozen=True)
class Import:
    """One import statement: where it is, what it names, whether it only runs for mypy."""

    file: Path
    line: int
    module: str  # absolute dotted name as written or as resolved from a relative import
    names: tuple[str, ...]  # the names after ``from X import``; empty for ``import X``
    type_checking_only: bool
    relative: bool


@dataclass
class Package:
    """What a package's files import and what its package.xml and setup.py declare."""

    name: str
    imports: list[Import] = field(default_factory=list)
    xml_depends: set[str] = field(default_factory=set)
    install_requires: set[str] = field(default_factory=set)


def package_files(pkg: str) -> list[Path]:
    """The Python files of a package's importable tree (setup.py is the build's, not its)."""
    return sorted((SRC / pkg / pkg).rglob("*.py"))


def module_name(path: Path) -> str:
    """Dotted module name of a file under src/<pkg>/."""
    pkg_root = path.relative_to(SRC).parts[0]
    rel = path.relative_to(SRC / pkg_root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    """True for ``if TYPE_CHECKING:`` and ``if typing.TYPE_CHECKING:``."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def iter_imports(path: Path) -> Iterator[Import]:
    """Every import in a file, at any depth (functions, classes, TYPE_CHECKING blocks)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    this = module_name(path)
    is_pkg = path.name == "__init__.py"

    def visit(node: ast.AST, tc: bool) -> Iterator[Import]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield Import(path, child.lineno, alias.name, (), tc, False)
            elif isinstance(child, ast.ImportFrom):
                names = tuple(a.name for a in child.names)
                if child.level == 0:
                    assert child.module is not None
                    yield Import(path, child.lineno, child.module, names, tc, False)
                else:
                    base = this.split(".") if is_pkg else this.split(".")[:-1]
                    base = base[: len(base) - (child.level - 1)]
                    mod = ".".join([*base, child.module] if child.module else base)
                    yield Import(path, child.lineno, mod, names, tc, True)
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    yield from visit(ast.Module(body=[stmt], type_ignores=[]), True)
                for stmt in child.orelse:
                    yield from visit(ast.Module(body=[stmt], type_ignores=[]), tc)
            else:
                yield from visit(child, tc)

    yield from visit(tree, False)


def _is_import_call(node: ast.AST) -> bool:
    """True for ``importlib.import_module(...)``, ``import_module(...)``, ``__import__(...)``."""
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    return (isinstance(f, ast.Attribute) and f.attr == "import_module") or (
        isinstance(f, ast.Name) and f.id in ("import_module", "__import__"))


def dynamic_imports(path: Path, modules: set[str]) -> list[Import]:
    """What a file loads by name at run time, as if it were imported at the call."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    calls = [n for n in ast.walk(tree) if _is_import_call(n)]
    if not calls:
        return []
    this = module_name(path)
    line = min(c.lineno for c in calls)  # type: ignore[attr-defined]
    named = sorted({n.value for n in ast.walk(tree)
                    if isinstance(n, ast.Constant) and n.value in modules})
    found = [*DYNAMIC_IMPORTS.get(this, ()), *named]
    assert found, (f"{path.relative_to(REPO)}:{line} loads a module by a computed name; "
                   f"list what it loads in DYNAMIC_IMPORTS of this test")
    return [Import(path, line, m, (), False, False) for m in found]


def all_modules() -> dict[str, Path]:
    """Every first-party module name -> its file."""
    return {module_name(f): f for pkg in LAYERS for f in package_files(pkg)}


def read_xml_depends(pkg: str) -> set[str]:
    """The run-time dependencies a package.xml declares (exec_depend and depend)."""
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3", f"{pkg}: package.xml format 3"
    assert root.findtext("name") == pkg, f"{pkg}: <name> in package.xml"
    return {(e.text or "").strip() for tag in ("exec_depend", "depend") for e in root.iter(tag)}


def read_install_requires(pkg: str) -> set[str]:
    """The ``install_requires`` list of a package's setup.py, read without running it."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "install_requires":
                    reqs = ast.literal_eval(kw.value)
                    # A version specifier, if any, is not part of the name.
                    return {str(r).split(";")[0].split("=")[0].split("<")[0].split(">")[0]
                            .strip() for r in reqs}
            return set()
    raise AssertionError(f"{pkg}: no setup() call in setup.py")


def load(pkg: str) -> Package:
    """Everything the checks need about one package."""
    p = Package(pkg, xml_depends=read_xml_depends(pkg), install_requires=read_install_requires(pkg))
    modules = set(all_modules())
    for f in package_files(pkg):
        p.imports.extend(iter_imports(f))
        p.imports.extend(dynamic_imports(f, modules))
    return p


def top(imp: Import) -> str:
    """The top-level name an import brings in."""
    return imp.module.split(".")[0]


def where(imp: Import) -> str:
    """file:line of an import, relative to the repository."""
    return f"{imp.file.relative_to(REPO)}:{imp.line}"


def classify(p: Package) -> tuple[dict[str, list[Import]], dict[str, list[Import]]]:
    """First-party and third-party imports of a package by top-level name (stdlib dropped)."""
    first: dict[str, list[Import]] = {}
    third: dict[str, list[Import]] = {}
    unknown: list[str] = []
    for imp in p.imports:
        if imp.relative:
            continue
        name = top(imp)
        if name == p.name or name in sys.stdlib_module_names:
            continue
        if name.startswith("twomass_"):
            first.setdefault(name, []).append(imp)
        elif name in THIRD_PARTY:
            third.setdefault(name, []).append(imp)
        else:
            unknown.append(f"{where(imp)}: {name}")
    assert not unknown, ("imports with no rosdep key in THIRD_PARTY of this test:\n  "
                         + "\n  ".join(unknown))
    return first, third


@functools.cache
def package(pkg: str) -> Package:
    """``load(pkg)``, once per test run."""
    return load(pkg)


@pytest.mark.parametrize("pkg", LAYERS)
def test_imports_are_declared_in_package_xml(pkg: str) -> None:
    """Every first- and third-party import of a package is an exec_depend of its package.xml."""
    p = package(pkg)
    first, third = classify(p)
    needed = {**{n: n for n in first}, **{n: THIRD_PARTY[n][0] for n in third}}
    missing = [f"{key} (import {n} at {where((first.get(n) or third[n])[0])})"
               for n, key in sorted(needed.items()) if key not in p.xml_depends]
    assert not missing, f"{pkg}/package.xml lacks <exec_depend> for: " + ", ".join(missing)


@pytest.mark.parametrize("pkg", LAYERS)
def test_package_xml_declares_nothing_unused(pkg: str) -> None:
    """Every exec_depend of a package.xml is imported somewhere in that package."""
    p = package(pkg)
    first, third = classify(p)
    used = set(first) | {THIRD_PARTY[n][0] for n in third}
    known = set(LAYERS) | {key for key, _ in THIRD_PARTY.values()}
    unused = sorted((p.xml_depends & known) - used)
    assert not unused, f"{pkg}/package.xml declares what no file of it imports: {unused}"
    strange = sorted(p.xml_depends - known)
    assert not strange, f"{pkg}/package.xml declares keys this test does not know: {strange}"


@pytest.mark.parametrize("pkg", LAYERS)
def test_install_requires_matches(pkg: str) -> None:
    """setup.py's install_requires names the same first-party and pip packages as the imports."""
    p = package(pkg)
    first, third = classify(p)
    want = set(first) | {d for n in third if (d := THIRD_PARTY[n][1]) is not None}
    got = p.install_requires
    assert got == want, (f"{pkg}/setup.py install_requires: missing {sorted(want - got)}, "
                         f"not imported {sorted(got - want)}")
    xml_first = {d for d in p.xml_depends if d.startswith("twomass_")}
    assert {d for d in got if d.startswith("twomass_")} == xml_first


@pytest.mark.parametrize("pkg", LAYERS)
def test_layer_order(pkg: str) -> None:
    """A package imports only packages below it in the layer order."""
    p = package(pkg)
    first, _ = classify(p)
    rank = LAYERS.index(pkg)
    upward = [f"{n} at {where(imps[0])}" for n, imps in sorted(first.items())
              if LAYERS.index(n) > rank]
    assert not upward, f"{pkg} imports packages above it: " + ", ".join(upward)


@pytest.mark.parametrize("pkg", LAYERS)
def test_find_packages_finds_every_module(pkg: str) -> None:
    """Every module lies in a package that setup.py's find_packages installs."""
    from setuptools import find_packages

    found = set(find_packages(where=str(SRC / pkg), include=[pkg, f"{pkg}.*"]))
    left_out = sorted(str(f.relative_to(REPO)) for f in package_files(pkg)
                      if ".".join(f.parent.relative_to(SRC / pkg).parts) not in found)
    assert not left_out, (f"{pkg}: modules outside any package find_packages finds (a "
                          f"folder without __init__.py is not installed): {left_out}")


def import_graph() -> dict[str, set[str]]:
    """Module -> first-party modules it imports (anywhere but under TYPE_CHECKING)."""
    files = all_modules()
    graph: dict[str, set[str]] = {m: set() for m in files}

    def resolve(name: str) -> str | None:
        # ``import a.b.c`` where c is a function or class: fall back to the module holding it.
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    for mod, path in files.items():
        for imp in [*iter_imports(path), *dynamic_imports(path, set(files))]:
            # TYPE_CHECKING imports never run, so they cannot close a cycle at import time.
            if imp.type_checking_only or top(imp) not in LAYERS:
                continue
            targets = [f"{imp.module}.{n}" for n in imp.names if f"{imp.module}.{n}" in files]
            if len(targets) < len(imp.names) or not imp.names:
                targets.append(imp.module)
            for t in targets:
                r = resolve(t)
                if r is not None and r != mod:
                    graph[mod].add(r)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected component of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[list[str]] = []
    counter = 0

    def strong(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)

    cycles = []
    for comp in sccs:
        members = set(comp)
        start = comp[0]
        # Breadth-first search back to the start inside the component gives a shortest cycle.
        prev: dict[str, str] = {}
        frontier = [start]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & members):
                    if w == start:
                        found = v
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        assert found is not None
        path = [found]
        while path[-1] != start:
            path.append(prev[path[-1]])
        cycles.append([*reversed(path), start])
    return cycles


def test_no_import_cycle() -> None:
    """No chain of imports among the modules of all packages leads back to where it began."""
    cycles = find_cycles(import_graph())
    text = "\n  ".join(" -> ".join(c) for c in cycles)
    assert not cycles, f"import cycles among modules:\n  {text}"


def test_contract_messages_cover_the_type_names() -> None:
    """Every ``pkg/msg/Type`` the code names is in CONTRACT_MESSAGES, which nodes load by name."""
    named = set()
    for path in all_modules().values():
        if path.name == "msgdefs.py":  # the message definitions themselves, not topic types
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and re.fullmatch(r"\w+/msg/\w+", node.value)):
                named.add(node.value.split("/")[0])
    assert named <= set(CONTRACT_MESSAGES), sorted(named - set(CONTRACT_MESSAGES))


def test_cycle_finder_finds_a_cycle() -> None:
    """The cycle check itself reports a cycle when there is one."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert find_cycles(graph) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []
