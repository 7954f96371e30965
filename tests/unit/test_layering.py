"""The one-way import rule: ``common/`` imports no other package of the project; ``world/``,
``agents/`` and ``coordinator/`` import only ``common/`` and themselves. Post-mission tooling under
``scripts/`` (and the tests) may import anything."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROJECT = ("common", "world", "agents", "coordinator", "scripts", "tests")
ALLOWED = {
    "common": {"common"},
    "world": {"common", "world"},
    "agents": {"common", "agents"},
    "coordinator": {"common", "coordinator"},
}


def imported_packages(path: Path, root: Path) -> list[tuple[int, str]]:
    """Every (line, top-level project package) that ``path`` imports, at any depth of the file
    (function-level imports count too); relative imports resolve to the file's own package."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [path.relative_to(root).parts[0]] if node.level else [node.module or ""]
        else:
            continue
        found += [(node.lineno, n.split(".")[0]) for n in names if n.split(".")[0] in PROJECT]
    return found


def layering_violations(root: Path = ROOT) -> list[str]:
    """``file:line imports X`` for every import that breaks the rule, in file order."""
    bad = []
    for package, allowed in ALLOWED.items():
        for path in sorted((root / package).rglob("*.py")):
            for line, imported in imported_packages(path, root):
                if imported not in allowed:
                    bad.append(f"{path.relative_to(root)}:{line} imports {imported} "
                               f"({package}/ may import only {', '.join(sorted(allowed))})")
    return bad


def test_imports_run_one_way() -> None:
    bad = layering_violations()
    assert not bad, "imports that break the layering:\n" + "\n".join(bad)


@pytest.mark.parametrize(("package", "source", "culprit"), [
    ("world", "from agents.control import Kinematics\n", "agents"),
    ("common", "def f():\n    import coordinator.node\n", "coordinator"),
    ("coordinator", "import scripts.analysis\n", "scripts"),
])
def test_the_check_names_the_file_and_line(tmp_path: Path, package: str, source: str,
                                           culprit: str) -> None:
    for name in ALLOWED:
        (tmp_path / name).mkdir()
    (tmp_path / package / "bad.py").write_text("import numpy\n" + source)
    bad = layering_violations(tmp_path)
    assert len(bad) == 1
    assert bad[0].startswith(f"{package}/bad.py:") and f"imports {culprit}" in bad[0]
