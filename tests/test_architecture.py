"""The layering of the code base, read from the source with `ast` (nothing is imported).

tl_core is the library and app is the dashboard on top of it: tl_core never imports app. Inside
each package the import graph has no cycle. In app every import statement counts, those under
`if TYPE_CHECKING:` and inside functions included; in tl_core the module-level ones (a lazy
import inside a function, how tl_core defers torch, runs only once every module is loaded).
The parts of a page are typed against `app.host`'s protocols, and the session offers what
they name.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_files(package: str) -> dict[str, Path]:
    """Every module of `package` by its dotted name; a package's `__init__` is named as the
    package."""
    modules = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def import_statements(tree: ast.Module, module_level_only: bool) -> Iterator[ast.stmt]:
    """`import` and `from ... import` statements; with `module_level_only`, those run when the
    module is imported (module and class bodies, `if`/`try`/`with` blocks, `TYPE_CHECKING`
    included), not those inside functions."""
    pending: list[ast.AST] = [tree]
    while pending:
        node = pending.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        for child in ast.iter_child_nodes(node):
            is_function = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if not (module_level_only and is_function):
                pending.append(child)


def absolute_from(module: str, is_package: bool, statement: ast.ImportFrom) -> str:
    """The module a `from ... import` names, relative imports resolved."""
    if statement.level == 0:
        return statement.module or ""
    parts = module.split(".") if is_package else module.split(".")[:-1]
    base = parts[: len(parts) - (statement.level - 1)]
    return ".".join([*base, statement.module] if statement.module else base)


def imported_names(module: str, path: Path, module_level_only: bool = False) -> Iterator[str]:
    """The dotted names this module imports: `import a.b` gives a.b; `from a import b, c`
    gives a.b and a.c (which of them are modules is for the caller to tell)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    for statement in import_statements(tree, module_level_only):
        if isinstance(statement, ast.Import):
            yield from (alias.name for alias in statement.names)
        else:
            source = absolute_from(module, is_package, statement)
            for alias in statement.names:
                yield source if alias.name == "*" else f"{source}.{alias.name}"


def target_module(name: str, modules: dict[str, Path]) -> str | None:
    """The module of `modules` that importing `name` runs explicitly: the longest known
    prefix (`app.views.view_title` is in `app.views`; `app.views.base` is itself). The parent
    packages that Python imports on the way make no edge of their own."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        prefix = ".".join(parts[:end])
        if prefix in modules:
            return prefix
    return None


def import_graph(package: str, module_level_only: bool) -> dict[str, set[str]]:
    modules = module_files(package)
    graph: dict[str, set[str]] = {module: set() for module in modules}
    for module, path in modules.items():
        for name in imported_names(module, path, module_level_only):
            target = target_module(name, modules)
            if target is not None and target != module:
                graph[module].add(target)
    return graph


def tangles(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm): the
    modules of each one import each other, in a cycle or several."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph[node]):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def cycle_within(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A shortest cycle through the component's first module (breadth first)."""
    start = min(component)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for successor in sorted(graph[node] & component):
                if successor == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if successor not in came_from:
                    came_from[successor] = node
                    following.append(successor)
        frontier = following
    raise AssertionError(f"no cycle in the component {sorted(component)}")


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each tangle, as [a, b, ..., a]."""
    return [cycle_within(graph, component) for component in tangles(graph)]


def described(graph: dict[str, set[str]]) -> str:
    lines = ["import cycles:"]
    for component in tangles(graph):
        cycle = cycle_within(graph, component)
        lines.append("  " + " -> ".join(cycle))
        others = sorted(component - set(cycle))
        if others:
            lines.append("    (in cycles with it too: " + ", ".join(others) + ")")
    return "\n".join(lines)


def test_tl_core_never_imports_app():
    offending = []
    for module, path in module_files("tl_core").items():
        for name in imported_names(module, path):
            if name == "app" or name.startswith("app."):
                offending.append(f"{module} imports {name}")
    assert not offending, "tl_core is the library under app:\n" + "\n".join(offending)


def test_the_app_import_graph_has_no_cycle():
    graph = import_graph("app", module_level_only=False)
    assert not tangles(graph), described(graph)


def test_the_tl_core_module_level_import_graph_has_no_cycle():
    graph = import_graph("tl_core", module_level_only=True)
    assert not tangles(graph), described(graph)


def class_members(path: Path, class_name: str) -> set[str]:
    """The names a class defines: methods, annotated names and `self.x = ...` assignments."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == class_name)
    names = set()
    for node in ast.walk(cls):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.ctx, ast.Store)
            and isinstance(node.value, ast.Name)
            and node.value.id == "self"
        ):
            names.add(node.attr)
    return names


def test_the_session_offers_what_its_guests_need():
    """Views, the lesson player and the classroom are typed against app.host's protocols;
    nothing checks types when the tests run, so this keeps the session up to them by name."""
    host = ROOT / "app" / "host.py"
    session = class_members(ROOT / "app" / "session.py", "ClientSession")
    for protocol in ("ViewHost", "LessonHost", "ClassroomMember"):
        missing = class_members(host, protocol) - session
        assert not missing, f"ClientSession lacks {sorted(missing)} of {protocol}"


def test_a_planted_cycle_is_found_and_printed():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"b"}, "e": {"a"}}
    assert cycles(graph) == [["a", "b", "c", "a"]]
    assert "a -> b -> c -> a\n    (in cycles with it too: d)" in described(graph)
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_relative_and_from_imports_resolve_to_modules():
    modules = {"app": Path(), "app.views": Path(), "app.views.base": Path()}
    assert target_module("app.views.base", modules) == "app.views.base"
    assert target_module("app.views.view_title", modules) == "app.views"
    assert target_module("numpy.linalg", modules) is None
    relative = ast.parse("from .base import View").body[0]
    assert isinstance(relative, ast.ImportFrom)
    assert absolute_from("app.views.walker", False, relative) == "app.views.base"
    assert absolute_from("app.views", True, relative) == "app.views.base"
