"""The import graph of ``sweep/`` and ``kernels/`` has no cycle, ``kernels`` imports nothing
from ``sweep``, and every module imports on its own (no hidden dependence on what was
imported before it)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("sweep", "kernels")


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or \
        (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def imports_of(path: Path, name: str, known: set[str]) -> set[str]:
    """Modules of ours that ``name`` imports, at module level or inside functions (lazy
    imports run too), leaving out ``if TYPE_CHECKING:`` blocks."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                for a in child.names:
                    if a.name.split(".")[0] in PACKAGES:
                        found.add(a.name)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:  # relative import
                    anchor = name.split(".") if is_pkg else name.split(".")[:-1]
                    anchor = anchor[: len(anchor) - (child.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                if base.split(".")[0] not in PACKAGES:
                    continue
                for a in child.names:
                    sub = f"{base}.{a.name}"
                    found.add(sub if sub in known else base)
            visit(child)

    visit(tree)
    found.discard(name)
    return {m for m in found if m in known}


def test_no_import_cycle():
    mods = modules()
    graph = {name: imports_of(path, name, set(mods)) for name, path in mods.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def walk(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                walk(nxt, path + [nxt])
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            walk(m, [m])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_kernels_import_nothing_from_sweep():
    """One direction between the packages: `sweep` may import `kernels`, never the other
    way round (what both need is in `kernels.contract`)."""
    mods = modules()
    graph = {name: imports_of(path, name, set(mods)) for name, path in mods.items()}
    kernel_mods = [m for m in graph if m == "kernels" or m.startswith("kernels.")]
    assert "kernels.newmark_batch" in kernel_mods and "kernels.layout" in kernel_mods
    bad = {m: sorted(i for i in graph[m] if i == "sweep" or i.startswith("sweep.")) for m in kernel_mods}
    assert not {m: i for m, i in bad.items() if i}, bad


def test_every_module_imports_on_its_own():
    """Each module imported in a fresh state of our packages (third-party modules stay
    loaded, to keep this quick)."""
    code = (
        "import importlib, sys\n"
        f"names = {sorted(modules())!r}\n"
        "bad = []\n"
        "for n in names:\n"
        "    for m in [m for m in sys.modules if m.split('.')[0] in ('sweep', 'kernels')]:\n"
        "        del sys.modules[m]\n"
        "    try:\n"
        "        importlib.import_module(n)\n"
        "    except Exception as e:\n"
        "        bad.append(f'{n}: {type(e).__name__}: {e}')\n"
        "print('\\n'.join(bad))\n"
        "sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]


def package_graph() -> dict[str, set[str]]:
    """Imports between the subpackages of ``sweep`` (``sweep.run``, ``sweep.study``, ...)
    and ``kernels``: an edge where any module of one imports any module of the other."""
    mods = modules()

    def package(m: str) -> str:
        parts = m.split(".")
        return ".".join(parts[:2]) if parts[0] == "sweep" and len(parts) > 2 or (
            len(parts) == 2 and mods[m].name == "__init__.py") else m if parts[0] == "sweep" else parts[0]

    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        for dep in imports_of(path, name, set(mods)):
            a, b = package(name), package(dep)
            if a != b:
                graph.setdefault(a, set()).add(b)
    return graph


# The one package cycle left: the [irregularity] section model (sweep/irregularity/config.py)
# builds on sweep.scenario.base, and the scenario's schema holds that model.
KNOWN_PACKAGE_CYCLES = {frozenset({"sweep.irregularity", "sweep.scenario"})}


def test_packages_depend_one_way():
    """No two packages import each other (lazy imports inside functions count): the run
    driver uses the study and the planning of a point (sweep.study.plan), never the other
    way round."""
    graph = package_graph()
    assert "sweep.study" in graph["sweep.run"] and "sweep.run" not in graph["sweep.study"]
    mutual = {frozenset({a, b}) for a, deps in graph.items() for b in deps if a in graph.get(b, ())}
    assert mutual <= KNOWN_PACKAGE_CYCLES, sorted(sorted(c) for c in mutual - KNOWN_PACKAGE_CYCLES)
