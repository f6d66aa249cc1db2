"""Lazy re-exports for the packages' ``__init__`` files (PEP 562 module ``__getattr__``).

A package keeps its public names in ``__all__`` and imports them inside an
``if TYPE_CHECKING:`` block, which mypy and editors read as ordinary imports. At run time
:func:`attach` reads that block from the package's source on the first access of one of
its names and imports the defining module then, so ``import tissuebench.physics`` does
not load numba, pandas or gmsh (docs/performance.md, Start-up). A resolved name is stored
in the package, so later lookups are plain attribute reads.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def exported_imports(source: str) -> dict[str, tuple[str, str]]:
    """``{public name: (module, attribute)}`` of the ``from M import A [as B]`` statements
    in the top-level ``if TYPE_CHECKING:`` blocks of ``source``."""
    import ast

    table: dict[str, tuple[str, str]] = {}
    for node in ast.parse(source).body:
        if not (isinstance(node, ast.If) and isinstance(node.test, ast.Name)
                and node.test.id == "TYPE_CHECKING"):
            continue
        for stmt in node.body:
            if isinstance(stmt, ast.ImportFrom) and stmt.module and not stmt.level:
                for alias in stmt.names:
                    table[alias.asname or alias.name] = (stmt.module, alias.name)
    return table


def attach(package: str, path: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package ``package`` whose ``__init__`` is at
    ``path``; its ``TYPE_CHECKING`` imports become attributes imported on first use."""
    table: dict[str, tuple[str, str]] = {}

    def origins() -> dict[str, tuple[str, str]]:
        if not table:
            with open(path, encoding="utf-8") as f:
                table.update(exported_imports(f.read()))
        return table

    def __getattr__(name: str) -> Any:
        try:
            module, attribute = origins()[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        if module == package:  # ``from <package> import <submodule>``
            value = importlib.import_module(f"{package}.{attribute}")
        else:
            try:
                value = getattr(importlib.import_module(module), attribute)
            except AttributeError:  # a submodule of another package, as ``from`` finds it
                value = importlib.import_module(f"{module}.{attribute}")
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(origins()))

    return __getattr__, __dir__
