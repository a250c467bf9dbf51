"""The package's structure (docs/architecture.md): no module imports another
module's private name, the imports form no cycle (module-level and those
inside functions alike), and the core modules name no case."""
import ast
import functools
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "codesign"
#: the modules of the core: they reach a case only through codesign.cases
CORE = ("scenario", "schema", "binding", "specs", "study", "episode", "store", "export", "rundir", "sweep", "report",
        "cli")


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules():
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(importer, is_package, node):
    """(module imported, names) of an ImportFrom, or of each alias of an Import."""
    if isinstance(node, ast.Import):
        return [(alias.name, []) for alias in node.names if alias.name.split(".")[0] == "codesign"]
    if node.level:
        base = importer.split(".")
        if not is_package:
            base = base[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "codesign":
        return []
    return [(target, [alias.name for alias in node.names])]


def _imports():
    return _imports_of(PACKAGE)


@functools.lru_cache(maxsize=None)
def _imports_of(package):
    """module -> [(line, imported module, names)] over every import statement."""
    modules = _modules()
    out = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        found = []
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, names in _resolve(name, path.name == "__init__.py", node):
                    # "from .pkg import module" imports the module
                    for n in names:
                        if f"{target}.{n}" in modules:
                            found.append((node.lineno, f"{target}.{n}", []))
                    found.append((node.lineno, target, [n for n in names if f"{target}.{n}" not in modules]))
        out[name] = found
    return out


def test_no_module_imports_a_private_name_of_another():
    offences = [f"{m}:{line} imports {n} from {target}" for m, found in _imports().items()
                for line, target, names in found for n in names
                if n.startswith("_") and not n.startswith("__") and target != m]
    assert not offences, "\n".join(offences)


def test_the_imports_form_no_cycle():
    modules = _modules()
    graph = {m: set() for m in modules}
    for m, found in _imports().items():
        for _, target, _ in found:
            if target in modules and target != m and not m.startswith(target + "."):
                graph[m].add(target)  # a module of a package may import its own package
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(cycles)


def test_the_walker_sees_a_cycle_and_a_private_import(tmp_path, monkeypatch):
    """The two checks above can fail: a made-up package with both faults."""
    pkg = tmp_path / "codesign"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import _hidden\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n_hidden = 1\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", pkg)
    with pytest.raises(AssertionError, match="imports _hidden from codesign.b"):
        test_no_module_imports_a_private_name_of_another()
    with pytest.raises(AssertionError, match="codesign.a -> codesign.b -> codesign.a"):
        test_the_imports_form_no_cycle()


@pytest.mark.parametrize("module", CORE)
def test_the_core_names_no_case(module):
    """The core modules import no case module and no BAT flight module."""
    found = _imports()[f"codesign.{module}"]
    bad = [f"line {line}: {target}" for line, target, _ in found
           if target.startswith(("codesign.flight", "codesign.cases.", "codesign.generic"))]
    assert not bad, bad
