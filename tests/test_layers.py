"""Data flows one way: model -> sim -> gait -> tasks -> learn -> analysis -> dash ->
commands/cli (README, Layout).

Every import of a `cassie_dash` module (top-level or inside a function, where the lazy imports
live) is checked against the importing module's layer: a lower layer never imports a higher one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cassie_dash"

# Rank of each top-level part of the package; a module may import ranks <= its own.
LAYERS = {
    "checks": 0,
    "io": 0,
    "model": 1,
    "sim": 2,
    "gait": 3,
    "tasks": 4,
    "learn": 5,
    "analysis": 6,
    "dash": 7,
    "commands": 8,
    "cli": 8,
    "__main__": 9,
}


def _part(module: str) -> str | None:
    """`cassie_dash.sim.cpu` -> `sim`; None for modules outside the package."""
    bits = module.split(".")
    if bits[0] != "cassie_dash":
        return None
    return bits[1] if len(bits) > 1 else "__init__"


def imports_of(path: Path, text: str | None = None) -> list[tuple[int, str]]:
    """(line, part) for every `cassie_dash` import in the file (or in `text`, read as if it
    were that file), relative ones resolved."""
    package = ["cassie_dash", *path.relative_to(SRC).parent.parts]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text() if text is None else text, str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            names = [f"{module}.{a.name}" for a in node.names]  # a.name may be a module
        else:
            continue
        found += [(node.lineno, p) for n in names if (p := _part(n)) not in (None, "__init__")]
    return found


def _modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if p.relative_to(SRC).parts[0] != "__init__.py")


def _own_part(path: Path) -> str:
    first = path.relative_to(SRC).parts[0]
    return first.removesuffix(".py")


def test_every_part_has_a_layer() -> None:
    parts = {_own_part(p) for p in _modules()}
    assert parts <= set(LAYERS), f"parts without a layer: {sorted(parts - set(LAYERS))}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_no_import_of_a_higher_layer(path: Path) -> None:
    own = _own_part(path)
    bad = [(line, p) for line, p in imports_of(path) if LAYERS[p] > LAYERS[own]]
    assert not bad, f"{path.relative_to(SRC)} ({own}) imports higher layers: {bad}"


def test_import_scan_sees_lazy_and_relative_imports() -> None:
    """The scanner itself: function-level, relative and package-level imports are all found."""
    text = "def f():\n    from cassie_dash.learn import policy\n\nfrom ..dash import trials\n"
    text += "from cassie_dash import tasks\nimport cassie_dash.analysis as A\nfrom .. import cli\n"
    found = imports_of(SRC / "sim" / "probe.py", text)
    assert sorted(found) == [(2, "learn"), (4, "dash"), (5, "tasks"), (6, "analysis"), (7, "cli")]
