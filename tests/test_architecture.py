"""The house keeps its plan: imports inside ``prefpolicy`` flow one way between its parts,
no module takes part in an import cycle, and no module imports another's private
(underscore) names.  docs/architecture.md describes the same rules."""

import ast
from collections import defaultdict
from pathlib import Path

import prefpolicy

PACKAGE = Path(prefpolicy.__file__).parent

# What each part may import of the others (besides itself).
MAY_IMPORT = {
    "core": set(),
    "store": set(),
    "reports": {"core"},
    "gym": {"core"},
    "service": {"core", "store"},
    "api": {"core", "store", "service"},
    "server": {"core"},
    "cli": {"core", "store", "service", "api", "server", "reports", "bench"},
    "bench": {"core", "store", "service", "api", "server"},
    # The client reuses the API's response models (prefpolicy.api.responses), nothing else.
    "client": {"api"},
    "": set(),  # prefpolicy/__init__.py
}

# Inside core, its subpackages are floors: each imports only those below it (and itself).
CORE_FLOORS = ["numerics", "sim", "answers", "model", "learn", "study"]


def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def imports(name: str, path: Path, known: set[str]):
    """(imported module, imported names, line) of every import in the module, anywhere
    in it (a function's imports count too: a cycle through them is still a cycle)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "prefpolicy":
                    yield alias.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "prefpolicy":
                continue
            names = [a.name for a in node.names]
            # ``from . import bounds`` imports the module prefpolicy.service.bounds
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
            for sub in submodules:
                yield sub, [], node.lineno
            rest = [n for n in names if f"{target}.{n}" not in known]
            if rest or not submodules:
                yield target, rest, node.lineno


def part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def graph():
    found = modules()
    edges = defaultdict(set)
    lines = {}
    for name, path in found.items():
        for target, names, line in imports(name, path, set(found)):
            edges[name].add(target)
            lines[name, target] = (line, names)
    return found, edges, lines


def test_parts_import_only_the_parts_below_them():
    _, edges, lines = graph()
    wrong = [f"{a} imports {b} (line {lines[a, b][0]})"
             for a, targets in edges.items() for b in targets
             if part(a) != part(b) and part(b) not in MAY_IMPORT[part(a)]
             and b != "prefpolicy"]
    assert not wrong, "\n".join(wrong)


def floor(module: str) -> int | None:
    """The floor of a module of core's subpackages (None outside them: core/__init__)."""
    parts = module.split(".")
    if len(parts) > 2 and parts[1] == "core":
        return CORE_FLOORS.index(parts[2]) if parts[2] in CORE_FLOORS else -1
    return None


def test_core_is_subpackages_by_concern():
    """Every module of core lives in one of its subpackages, each with an ``__all__`` face."""
    found = modules()
    loose = [name for name in found if name.startswith("prefpolicy.core.")
             and floor(name) == -1]
    assert not loose, loose
    for sub in CORE_FLOORS:
        tree = ast.parse(found[f"prefpolicy.core.{sub}"].read_text())
        names = [t.id for node in tree.body if isinstance(node, ast.Assign)
                 for t in node.targets if isinstance(t, ast.Name)]
        assert "__all__" in names, f"prefpolicy.core.{sub} has no __all__"


def test_core_floors_import_only_the_floors_below_them():
    _, edges, lines = graph()
    wrong = [f"{a} imports {b} (line {lines[a, b][0]})"
             for a, targets in edges.items() for b in targets
             if floor(a) is not None and floor(b) is not None and floor(b) > floor(a)]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    found, edges, _ = graph()
    # Tarjan's strongly connected components, iteratively.
    index, low, on_stack, stack, cycles, counter = {}, {}, set(), [], [], [0]
    for root in found:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in found:
                    continue
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1 or node in edges[node]:
                        cycles.append(sorted(component))
    assert not cycles, cycles


def test_no_module_imports_another_modules_private_names():
    found, edges, lines = graph()
    wrong = []
    for (a, b), (line, names) in lines.items():
        if a == b:
            continue
        wrong += [f"{a} line {line}: {b}.{n}" for n in names if n.startswith("_")
                  and not n.startswith("__")]
    for name, path in found.items():
        # module._name on a module imported as a whole
        aliases = {}
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level or isinstance(
                    node, ast.ImportFrom) and (node.module or "").startswith("prefpolicy"):
                for alias in node.names:
                    aliases[alias.asname or alias.name] = alias.name
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id in aliases and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                wrong.append(f"{name} line {node.lineno}: {node.value.id}.{node.attr}")
    assert not wrong, "\n".join(sorted(set(wrong)))


def test_modules_of_one_name_are_one_concept_at_two_layers_and_say_so():
    """Two modules of the same name in different packages are the same concept at two
    layers (a route and the operation, a bench and what it measures), and each one's
    docstring names the other(s) by path (``service/audit.py``)."""
    by_name = defaultdict(list)
    for _name, path in modules().items():
        if path.name != "__init__.py":
            by_name[path.name].append(path)
    silent = []
    for group in by_name.values():
        for path in group:
            doc = ast.get_docstring(ast.parse(path.read_text())) or ""
            for other in group:
                if other != path and str(other.relative_to(PACKAGE)) not in doc:
                    silent.append(f"{path.relative_to(PACKAGE)} does not name "
                                  f"{other.relative_to(PACKAGE)}")
    assert not silent, "\n".join(silent)
