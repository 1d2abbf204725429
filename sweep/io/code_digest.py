"""The code digest: which pantosweep code computed a run's parts and saved batch states.

``code_digest()`` is the package version and the first 16 hex digits of a SHA-256 over the
source that results depend on, ``"0.1.0+3f2a9c0d1e4b5a67"``. Every ``.py`` file of the
``sweep`` and ``kernels`` packages counts, in the order of their paths relative to the
directory holding the packages, except those that cannot change what a run computes or
writes into its tables (`EXCLUDED`):

- ``sweep/cli/``: argument parsing, the progress bar and messages; what it passes to the
  driver (scenario, arch, workers, resume) is recorded per invocation, and the scenario's
  values are in the run's fingerprint;
- ``sweep/report/``: figures and report.html, drawn from the finished tables.

Each file counts by its syntax tree (`ast.dump`, without line numbers) with the docstrings of
the module, its classes and functions removed, so that comments, docstrings and layout do
not change the digest; any other edit does (a test checks it). The tree's form is Python's
own, so another Python version may give another digest. No project imports: pool workers
compute it without loading the solver (once per process).
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from importlib import metadata
from pathlib import Path

PACKAGES = ("sweep", "kernels")
# Relative paths (POSIX, with the trailing "/") of the folders whose files do not count.
EXCLUDED = ("sweep/cli/", "sweep/report/")
# The source tree this module belongs to: the directory holding `sweep` and `kernels`.
ROOT = Path(__file__).resolve().parents[2]
DIGITS = 16


def package_version() -> str:
    """The installed distribution's version (what ``pantosweep --version`` prints), else the
    package's ``__version__`` (a source tree that is not installed)."""
    try:
        return metadata.version("pantosweep")
    except metadata.PackageNotFoundError:
        from sweep import __version__

        return __version__


def source_files(root: Path) -> list[Path]:
    """The ``.py`` files that count, sorted by their path relative to ``root``."""
    files = []
    for pkg in PACKAGES:
        for path in (root / pkg).rglob("*.py"):
            rel = path.relative_to(root).as_posix()
            if not rel.startswith(EXCLUDED):
                files.append((rel, path))
    return [p for _, p in sorted(files)]


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:]
    return tree


def source_sha256(root: str | Path) -> str:
    """SHA-256 (hex) of the counted source under ``root`` (not cached: tests point it at a
    copy of the tree)."""
    root = Path(root)
    h = hashlib.sha256()
    for path in source_files(root):
        tree = _without_docstrings(ast.parse(path.read_bytes(), filename=str(path)))
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(ast.dump(tree).encode() + b"\0")
    return h.hexdigest()


def tree_digest(root: str | Path, version: str | None = None) -> str:
    """``VERSION+HEX``: ``version`` (default `package_version`) and the first `DIGITS` hex
    digits of `source_sha256` of ``root``."""
    return f"{version or package_version()}+{source_sha256(root)[:DIGITS]}"


@lru_cache(maxsize=1)
def code_digest() -> str:
    """The digest of the code this process runs (computed once per process)."""
    return tree_digest(ROOT)
