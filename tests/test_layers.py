"""The layers of prvd import in one direction only (README, "Project layout"): a stage reads
the stages before it through their public names, never a stage beside or above it."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "prvd"
BOTTOM = {"errors", "geometry", "schema", "rig", "markers", "demo", "tracks", "command"}
# What each part may import besides itself and the bottom layer.
ALLOWED = {
    "world": set(),
    "sim": {"world"},
    "vision": set(),
    "learn": set(),
    "program": {"learn"},
    "robot": {"world", "program", "learn"},
}
BOTTOM_ALLOWED = {"errors", "geometry", "schema", "rig", "markers"}  # what the bottom layer may import


def _part(module: str) -> str:
    """'prvd.robot.execute' -> 'robot'; 'prvd' -> ''."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path):
    """(imported module, imported names, line) of every prvd import in ``path``."""
    module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            if not node.module and node.level:  # from . import x: x may be a module
                for name in names:
                    sub = PACKAGE.parent.joinpath(*f"{target}.{name}".split("."))
                    is_module = sub.with_suffix(".py").is_file() or sub.is_dir()
                    if is_module:
                        yield f"{target}.{name}", [], node.lineno
                    else:
                        yield target, [name], node.lineno
            else:
                yield target, names, node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, [], node.lineno


SOURCES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_layers(path):
    own = _part(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
    for target, names, line in _imports(path):
        if not target.startswith("prvd.") or target == "prvd":
            continue
        part = _part(target)
        where = f"{path.relative_to(PACKAGE)}:{line} imports {target}"
        if part == own:
            continue
        if own in ("pipeline", "cli", "__init__", "__main__", ""):
            continue  # the top ties the stages together
        if own in BOTTOM:
            assert part in BOTTOM_ALLOWED, where
            continue
        assert part in BOTTOM or part in ALLOWED[own], where
        private = [n for n in names if n.startswith("_")]
        assert not private, f"{where}: private names {private}"
