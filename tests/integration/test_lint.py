"""`make lint` and its import-linter contracts catch a layering break, on a copy of the tree.

The tracked files are copied into a temporary folder and `make lint` (ruff check, ruff format
--check, lint-imports) runs there with this venv, the copy first on the import path: the
package is installed editable from the real tree, so without that the copy's edits would go
unseen. The real tree is never modified.
"""

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.prefix) / "bin" / "lint-imports"


def tracked_copy(dest: Path) -> Path:
    """Copy every tracked file (as it is in the working tree now) into dest."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("no git checkout to list the tracked files of")
    listing = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True, timeout=30
    ).stdout.decode()
    for name in filter(None, listing.split("\0")):
        source = ROOT / name
        if not source.is_file():  # tracked but deleted in the working tree right now
            continue
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    return dest


def lint_imports(tree: Path) -> subprocess.CompletedProcess:
    """The Makefile's `$(VENV)/bin/lint-imports`, run in tree with tree first on sys.path."""
    env = dict(os.environ, PYTHONPATH=str(tree), COLUMNS="200", NO_COLOR="1", TERM="dumb")
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--no-logo"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def bpy_contract_name(tree: Path) -> str:
    config = tomllib.loads((tree / "pyproject.toml").read_text())
    names = [  # the contract that covers the trainer (others keep named modules Blender-free)
        c["name"]
        for c in config["tool"]["importlinter"]["contracts"]
        if "bpy" in c.get("forbidden_modules", []) and "trainer" in c.get("source_modules", [])
    ]
    assert len(names) == 1, names
    return names[0]


@pytest.fixture(scope="module")
def copy_root(tmp_path_factory) -> Path:
    if not LINT_IMPORTS.exists():
        pytest.skip(f"no lint-imports in {LINT_IMPORTS.parent} (pip install -e '.[test]')")
    return tracked_copy(tmp_path_factory.mktemp("tree"))


def test_makefile_lint_runs_lint_imports():
    recipe = re.search(r"^lint:.*\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), re.MULTILINE)
    assert recipe is not None, "no lint target in the Makefile"
    assert "$(VENV)/bin/lint-imports" in recipe.group(1)


def test_contracts_kept_on_the_unmodified_tree(copy_root):
    env = dict(os.environ, PYTHONPATH=str(copy_root))
    origin = subprocess.run(
        [sys.executable, "-c", "import importlib.util; print(importlib.util.find_spec('trainer').origin)"],
        cwd=copy_root,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout.strip()
    assert Path(origin).resolve().is_relative_to(copy_root.resolve()), origin

    result = lint_imports(copy_root)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def make_lint(tree: Path) -> subprocess.CompletedProcess:
    """`make lint` in tree with this venv, the copy first on sys.path; never re-runs setup there."""
    venv = Path(sys.prefix)
    env = dict(os.environ, PYTHONPATH=str(tree), COLUMNS="200", NO_COLOR="1", TERM="dumb")
    stamp = venv / ".installed-all"
    command = ["make", "--no-print-directory", "lint", f"VENV={venv}", "-o", str(stamp)]
    return subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, timeout=300)


def test_bpy_in_the_trainer_breaks_the_bpy_contract(copy_root, tmp_path):
    """An import ruff has nothing against (used, inside a function), so make lint fails on the layering alone."""
    if shutil.which("make") is None:
        pytest.skip("no make")
    broken = tracked_copy(tmp_path / "broken")
    model = broken / "trainer" / "model.py"
    model.write_text(
        model.read_text()
        + "\n\ndef _blender_scene():  # deliberate: the trainer must never import Blender\n"
        + "    import bpy\n\n    return bpy.context.scene\n"
    )

    result = make_lint(broken)
    out = result.stdout + result.stderr
    assert result.returncode != 0, out
    assert "All checks passed!" in out and "would be reformatted" not in out  # ruff had no objection
    assert f"{bpy_contract_name(broken)} BROKEN" in out
    # the copy's module, not the real tree's (which has no such import), was analysed
    assert re.search(r"trainer\.model -> bpy \(l\.\d+\)", out), out
    assert (ROOT / "trainer" / "model.py").read_text() != model.read_text()


def test_make_lint_passes_on_the_unmodified_tree(copy_root):
    if shutil.which("make") is None:
        pytest.skip("no make")
    result = make_lint(copy_root)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout
