"""The benchmarks and scripts are run by hand, not by the suite: what they take from the
package must still exist (a moved or renamed name breaks them silently otherwise)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*ROOT.glob("benchmarks/*.py"), *ROOT.glob("scripts/*.py")])


def _package_imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) of every ``mocapnet_total`` import in a file (name None: the module)."""
    out: list[tuple[str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mocapnet_total"):
            out += [(node.module, a.name) for a in node.names]  # type: ignore[misc]
        elif isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names if a.name.startswith("mocapnet_total")]
    return out


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_what_a_script_takes_from_the_package_exists(path: Path) -> None:
    imports = _package_imports(path)
    if not imports:
        pytest.skip(f"{path.name} takes nothing from the package")
    for module, name in imports:
        mod = importlib.import_module(module)
        if name is not None and not hasattr(mod, name):
            importlib.import_module(f"{module}.{name}")  # a submodule, or ImportError
