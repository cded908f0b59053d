"""fe2dem has no import circle: a walk over the imports of its modules (module-level and
inside functions, relative and absolute) finds no cycle. (dem_kernel's:
tests/dem/test_dem_import_cycles.py, with this walker.)"""

import ast
import pathlib

REPO = pathlib.Path(__file__).parents[2]


def package_imports(package: str, root: pathlib.Path | None = None) -> dict[str, set[str]]:
    """Module name -> the modules of the flat package ``package`` (folder ``root``,
    default the repository's) it imports."""
    root = REPO / package if root is None else root
    modules = {p.stem for p in root.glob("*.py")}
    graph = {}
    for path in root.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 1 or (node.module or "").startswith(package):
                    mod = (node.module or "").removeprefix(package).lstrip(".")
                    if mod:
                        deps.add(mod.split(".")[0])
                    else:                       # from . import x / from fe2dem import x
                        deps.update(a.name for a in node.names if a.name in modules)
            elif isinstance(node, ast.Import):
                deps.update(a.name.split(".")[1] for a in node.names
                            if a.name.startswith(package + "."))
        graph[path.stem] = (deps & modules) - {path.stem, "__init__"}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as a list of nodes, or None (depth-first search)."""
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = "done"
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_fe2dem_has_no_import_circle():
    graph = package_imports("fe2dem")
    assert "coupling" in graph and "mechanics" in graph["coupling"]    # the walk sees them
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle)
