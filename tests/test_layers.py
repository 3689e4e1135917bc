"""The package's architecture: one folder a layer, imports only downward, small modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    "dbfc_gym.errors": 0.0,
    "dbfc_gym.validation": 0.5,
    "dbfc_gym.spatial": 0.5,
    "dbfc_gym.model": 1,
    "dbfc_gym.sim": 2,
    "dbfc_gym.dbfc": 2,
    "dbfc_gym.laws": 3,
    "dbfc_gym.walking": 4,
    "dbfc_gym.demo": 5,
    "dbfc_gym._registration": 5,
    "dbfc_gym": 6,  # the package's __init__: the public API
    "envs": 7,
    "agents": 8,
}
"""Layer of each unit (a module, or a folder for everything in it); a unit may import its own
folder and lower layers. sim and dbfc share a layer and never import each other: the plant and the
controller meet only in the environments."""
PACKAGES = ("dbfc_gym", "envs", "agents")
MAX_LINES = 430


def _unit(module: str) -> str:
    """The LAYERS key that ``module`` (dotted name) belongs to."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in LAYERS:
            return key
    raise KeyError(module)


def _modules():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            yield ".".join(parts), path


def _imports(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
    return [name for name in found if name.split(".")[0] in PACKAGES]


@pytest.mark.parametrize(("module", "path"), list(_modules()), ids=lambda v: str(v) if isinstance(v, str) else "")
def test_imports_only_go_down(module: str, path: Path) -> None:
    own = _unit(module)
    for imported in _imports(path):
        target = _unit(imported)
        if target == own:
            continue
        assert LAYERS[target] < LAYERS[own], (
            f"{module} (layer {LAYERS[own]}) imports {imported} (layer {LAYERS[target]}): imports must go down"
        )


def test_the_dbfc_layer_never_imports_command_generators() -> None:
    for module, path in _modules():
        if _unit(module) == "dbfc_gym.dbfc":
            bad = [m for m in _imports(path) if _unit(m) in ("dbfc_gym.laws", "dbfc_gym.walking", "dbfc_gym.sim")]
            assert not bad, f"{module} imports {bad}"


def test_the_core_does_not_import_torch_or_sb3() -> None:
    for module, path in _modules():
        if _unit(module) in ("agents",):
            continue
        tree = ast.parse(path.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
        assert not [n for n in names if n.split(".")[0] in ("torch", "stable_baselines3")], module


@pytest.mark.parametrize(("module", "path"), list(_modules()), ids=lambda v: str(v) if isinstance(v, str) else "")
def test_modules_stay_small(module: str, path: Path) -> None:
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{module} has {n} lines (> {MAX_LINES}): split it by concept"
