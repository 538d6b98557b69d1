"""The folders are the layers, and imports point down only (a module never imports from a
layer above its own): the system math knows nothing of obstacles, planners nothing of files,
formats nothing of the command line."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path("dfmt_cli")
# lowest first; a module may import from its own layer and the ones before it
LAYERS = [
    {"errors", "values", "files", "limits", "progress", "version", "crash", "threads",
     "clock", "provenance", "verify", "jit", "compiling", "pages", "blas_threads"},
    {"dynamics"},
    {"world"},
    {"planning"},
    {"formats"},
    {"bench"},
    {"commands", "display", "display_bench", "cli_support", "cli", "cli_server", "server", "fork",
     "relay"},
]


def layer_of(parts: tuple[str, ...]) -> int:
    """The layer of dfmt_cli.<parts>; the package itself (its __init__) is above them all."""
    head = parts[0] if parts else ""
    for rank, names in enumerate(LAYERS):
        if head in names:
            return rank
    return len(LAYERS)


def imported(module: Path) -> list[tuple[str, ...]]:
    """The dfmt_cli modules `module` imports, as paths inside the package."""
    here = module.relative_to(PACKAGE).with_suffix("").parts[:-1]
    out = []
    for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                if node.module:
                    out.append((*base, *node.module.split(".")))
                else:  # from . import x: x is a module of `base`, or a name of its __init__
                    out += [(*base, a.name) if base else (a.name,) if any(
                        a.name in names for names in LAYERS) else () for a in node.names]
            elif node.module and node.module.startswith("dfmt_cli"):
                out.append(tuple(node.module.split(".")[1:]))
        elif isinstance(node, ast.Import):
            out += [tuple(a.name.split(".")[1:]) for a in node.names
                    if a.name.startswith("dfmt_cli.")]
    return out


def test_every_import_points_to_the_same_or_a_lower_layer():
    modules = [m for m in PACKAGE.rglob("*.py") if m != PACKAGE / "__init__.py"]
    assert len(modules) > 30
    upward = []
    for module in modules:
        own = layer_of(module.relative_to(PACKAGE).with_suffix("").parts)
        for target in imported(module):
            if layer_of(target) > own:
                upward.append(f"{module} imports dfmt_cli.{'.'.join(target)}")
    assert not upward, "\n".join(upward)


def test_no_module_is_over_400_lines_and_the_cli_stays_thin():
    sizes = {m: len(m.read_text(encoding="utf-8").splitlines()) for m in PACKAGE.rglob("*.py")}
    assert max(sizes.values()) <= 400, max(sizes, key=sizes.get)
    assert sizes[PACKAGE / "cli.py"] < 250
