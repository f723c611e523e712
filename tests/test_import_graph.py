"""The package's imports point one way: no module-level circle, and no deferred import that hides one.

The graph is read from the sources (``ast``): an edge for every ``import`` of a
``pvf_gym`` or ``agents`` module at module level (``if TYPE_CHECKING:`` blocks left out, as
they never run), and separately every import inside a function. A deferred import whose
target reaches back to the importing module through module-level imports is a circle that
only the deferral keeps from failing.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pvf_gym", "agents")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(node: ast.Import | ast.ImportFrom, here: str, known: set[str]) -> set[str]:
    """The package modules an import statement loads (a ``from X import y`` may name a module)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            base = ".".join(here.split(".")[: -node.level] + ([base] if base else []))
        names = [base] + [f"{base}.{a.name}" for a in node.names]
    found = set()
    for name in names:
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name:
            found.add(name)
    return found


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def import_graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(module-level edges, deferred edges) between the package modules."""
    files = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    known = set(files)
    top: dict[str, set[str]] = {m: set() for m in files}
    deferred: dict[str, set[str]] = {m: set() for m in files}

    def walk(node: ast.AST, here: str, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                (deferred if in_function else top)[here] |= _targets(child, here, known) - {here}
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            walk(child, here, inner)

    for name, path in files.items():
        walk(ast.parse(path.read_text(encoding="utf-8")), name, False)
    # Importing a.b.c runs a/__init__ and a/b/__init__ first.
    for name in files:
        parent = name.rpartition(".")[0]
        if parent in known:
            top[name].add(parent)
    return top, deferred


def _reaches(graph: dict[str, set[str]], start: str, goal: str) -> list[str] | None:
    """A path start → … → goal along the graph, or None."""
    stack, seen = [(start, [start])], {start}
    while stack:
        node, path = stack.pop()
        for nxt in sorted(graph[node]):
            if nxt == goal:
                return [*path, nxt]
            if nxt not in seen:
                seen.add(nxt)
                stack.append((nxt, [*path, nxt]))
    return None


def _is_package_of(a: str, b: str) -> bool:
    return b.startswith(a + ".")


def _circle(top: dict[str, set[str]], module: str, target: str) -> list[str] | None:
    """The way ``target`` imports ``module`` back, unless only through ``module``'s packages.

    A package's ``__init__`` importing its own modules, and a module reaching its own package
    (whose ``__init__`` already runs when the module does), are no circle.
    """
    if _is_package_of(module, target) or _is_package_of(target, module):
        return None
    back = _reaches(top, target, module)
    if back and not any(_is_package_of(x, module) for x in back[1:-1]):
        return back
    return None


def test_no_module_level_import_circle() -> None:
    top, _ = import_graph()
    circles = [
        " → ".join([module, *back])
        for module, targets in top.items()
        for target in targets
        if (back := _circle(top, module, target))
    ]
    assert not circles, "\n".join(sorted(circles)[:10])


def test_no_deferred_import_breaks_a_circle() -> None:
    top, deferred = import_graph()
    hidden = [
        f"{module} defers {target}, which imports it back: " + " → ".join(back)
        for module, targets in deferred.items()
        for target in targets
        if (back := _circle(top, module, target))
    ]
    assert not hidden, "\n".join(sorted(hidden))


def test_the_check_sees_a_circle_but_not_a_package_init() -> None:
    top = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set(), "p": {"p.x"}, "p.x": {"p"}}
    assert _circle(top, "a", "b") == ["b", "c", "a"]
    assert _circle(top, "d", "a") is None
    assert _circle(top, "p.x", "p") is None
