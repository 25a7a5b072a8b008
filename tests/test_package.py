"""Package layout and layering rules that the architecture promises."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tiltti.cli import main

REPO_ROOT = Path(__file__).resolve().parents[1]


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_kernels_import_nothing_above_them():
    # kernels: numpy + taichi + standard library + their own modules only.
    for path in sorted((REPO_ROOT / "kernels").glob("*.py")):
        for name in _imported_modules(path):
            if name.startswith("tiltti"):
                assert name.startswith("tiltti.kernels"), f"{path.name} imports {name}"
            assert not name.startswith(("xarray", "scipy", "matplotlib", "netCDF4")), (
                f"{path.name} imports {name}"
            )


def test_core_does_not_import_ensembles_or_validation():
    for path in sorted((REPO_ROOT / "tiltti").glob("*.py")):
        if path.name in ("cli.py", "bench.py"):
            continue  # the command line sits on top of every layer
        for name in _imported_modules(path):
            assert not name.startswith(("tiltti.ensembles", "tiltti.validation")), (
                f"{path.name} imports {name}"
            )


def test_taichi_initialises_once(taichi_runtime):
    from tiltti.kernels.runtime import init_taichi

    assert init_taichi() is taichi_runtime
    assert taichi_runtime.cache_dir is not None
    with pytest.raises(RuntimeError, match="already initialised"):
        init_taichi(threads=taichi_runtime.threads + 1)


def test_cli_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "bench" in capsys.readouterr().out
