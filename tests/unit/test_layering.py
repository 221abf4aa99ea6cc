"""The import-linter contracts of pyproject.toml hold on the tree, and each one fails on a
deliberate violation planted in a copy of the tree (so a contract that can never fail would
show up here)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(not LINT.exists(), reason="import-linter is not installed (make test installs it)")


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LINT), "--no-cache", str(tree / "pyproject.toml")], cwd=tree, text=True,
                          capture_output=True, timeout=120, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"})


@pytest.fixture(scope="module")
def tree_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dst = tmp_path_factory.mktemp("tree")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "cases")
    for pkg in ("auslun_core", "gcs_server"):
        shutil.copytree(ROOT / pkg, dst / pkg, ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def test_the_tree_keeps_every_contract(tree_copy: Path) -> None:
    res = _lint(tree_copy)
    assert res.returncode == 0 and "BROKEN" not in res.stdout, res.stdout + res.stderr
    assert "Contracts: 4 kept, 0 broken" in res.stdout


# (module to plant the import in, the import, the contract that must break)
VIOLATIONS = [
    ("auslun_core/planning/polar.py", "import threading", "The pure core imports no shell"),
    ("auslun_core/supervision/run.py", "import auslun_core.drivers.mavlink", "The pure core imports no shell"),
    ("auslun_core/estimation/ekf.py", "import cv2", "The pure core imports no shell"),
    ("auslun_core/drivers/video/matching.py", "import gcs_server.app", "The drivers (shells) import neither"),
    ("auslun_core/planning/coverage.py", "import auslun_core.supervision.modes", "Core layers"),
    ("auslun_core/estimation/gating.py", "import auslun_core.planning.plan", "Core layers"),
]


@pytest.mark.parametrize(("module", "line", "contract"), VIOLATIONS)
def test_a_planted_violation_breaks_its_contract(tree_copy: Path, tmp_path: Path, module: str, line: str,
                                                 contract: str) -> None:
    bad = tmp_path / "bad"
    shutil.copytree(tree_copy, bad)
    path = bad / module
    path.write_text(path.read_text() + f"\n{line}  # planted by the test\n")
    res = _lint(bad)
    assert res.returncode != 0
    broken = res.stdout.split("Broken contracts")[-1]
    assert contract in broken, res.stdout
