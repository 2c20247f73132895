"""The package's parts and the one-way direction of their imports (an ast walk, nothing imported).

Every intra-package import (``from . import``, ``from ..x import``,
``from armdyn_ros.x import``, ``import armdyn_ros.x``) of every module is
resolved to the part it names; the part graph must follow ``ORDER`` (a part
imports only parts after it), and the module graph must have no cycle.  The
core is cut in rooms of its own (``core.settings`` on top; ``core.simulation``
and ``core.estimation``, which never import each other; ``core.dynamics``;
``core.native`` at the bottom) under the same rule; the face
``armdyn_ros.core`` re-exports the common names and sits above its rooms.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "armdyn_ros"
#: the parts in data-flow order: each may import only the parts of later groups
ORDER = (("cli",), ("recordings", "demo"), ("figures",), ("node", "sim", "client"), ("ros",), ("wire",),
         ("core",),
         ("core.settings",), ("core.simulation", "core.estimation"), ("core.dynamics",),
         ("core.native",))
CORE_ROOMS = {part.split(".")[1] for group in ORDER for part in group if part.startswith("core.")}
RANK = {part: rank for rank, group in enumerate(ORDER) for part in group}
TOP_LEVEL = {"__init__.py"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """Dotted armdyn_ros modules (or packages) imported anywhere in ``path``."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    modules = {module_name(p) for p in PACKAGE.rglob("*.py")}
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "armdyn_ros")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "armdyn_ros":
                target = node.module
            else:
                continue
            submodules = {f"{target}.{a.name}" for a in node.names} & modules
            out.update(submodules)    # from pkg import module: that module
            if len(submodules) < len(node.names):
                out.add(target)       # from module import names (or names of a package face)
    return {m for m in out if m in modules and m != name}


def part_of(module: str) -> str | None:
    parts = module.split(".")
    if len(parts) > 2 and parts[1] == "core" and parts[2] in CORE_ROOMS:
        return f"core.{parts[2]}"
    return parts[1] if len(parts) > 1 else None


def graphs() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    modules, parts = {}, {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        modules[name] = imported_modules(path)
        src = part_of(name)
        for target in modules[name]:
            dst = part_of(target)
            if src and dst and dst != src:
                parts.setdefault(src, set()).add(dst)
    return modules, parts


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state, stack = {}, []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_every_module_is_in_a_part():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert set(top) <= TOP_LEVEL, f"modules at the top level: {top}"
    folders = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())
    assert sorted(folders) == sorted(p for p in RANK if "." not in p), folders
    core = PACKAGE / "core"
    rooms = {p.stem for p in core.glob("*.py") if p.name != "__init__.py"}
    rooms |= {p.name for p in core.iterdir() if (p / "__init__.py").is_file()}
    assert rooms == CORE_ROOMS, f"core/ holds {sorted(rooms)}, the order names {sorted(CORE_ROOMS)}"


def test_every_part_says_what_it_owns():
    for part in RANK:
        path = PACKAGE.joinpath(*part.split("."))
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        doc = ast.get_docstring(ast.parse(path.read_text()))
        assert doc, f"{path.relative_to(PACKAGE.parent)} has no docstring"


def test_parts_import_one_way():
    _, parts = graphs()
    wrong = [f"{src} -> {dst}" for src, dsts in parts.items() for dst in dsts
             if RANK[dst] <= RANK[src]]
    assert not wrong, f"imports against the data flow {ORDER}: {wrong}"


def test_no_module_import_cycle():
    modules, _ = graphs()
    assert find_cycle(modules) is None, f"import cycle: {' -> '.join(find_cycle(modules))}"


def test_core_is_ros_free():
    for path in (PACKAGE / "core").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            bad = [n for n in names if n.split(".")[0] in ("rclpy", "rcl_interfaces")
                   or n.endswith((".msg", ".srv", ".action"))]
            assert not bad, f"{path.name} imports {bad}"


if __name__ == "__main__":
    modules, parts = graphs()
    for src in sorted(parts, key=lambda p: RANK[p]):
        print(f"{src:16s} -> {', '.join(sorted(parts[src], key=lambda p: RANK[p]))}")
    print("module cycle:", find_cycle(modules))
