"""tissuebench: an open workbench for designing hand-held soft-tissue meters.

The import package gathers the project's top-level folders as subpackages, in the order
data flows through them: :mod:`tissuebench.designspace` (designs, tissues, presets),
:mod:`tissuebench.meshing` (gmsh geometry and tagged meshes), :mod:`tissuebench.physics`
(finite-strain models and readings), :mod:`tissuebench.studies` (sensitivity studies,
optimisation, the command line) and :mod:`tissuebench.dashboards` (plotly pages of stored
results). Nothing heavy is imported here, and ``__version__`` is read from the installed
metadata on first use (``importlib.metadata`` alone is a noticeable part of a light
command's start-up), so ``tissuebench --version`` stays instant.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__all__ = ["__version__"]

if TYPE_CHECKING:
    __version__: str
else:
    def __getattr__(name: str) -> str:
        if name != "__version__":
            raise AttributeError(f"module 'tissuebench' has no attribute {name!r}")
        from importlib import metadata

        try:
            version = metadata.version("tissuebench")
        except metadata.PackageNotFoundError:  # pragma: no cover - source tree without an install
            version = "0+unknown"
        globals()["__version__"] = version
        return version
