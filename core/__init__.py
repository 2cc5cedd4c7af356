"""Skybake core: atmospheric-scattering sky models in numpy.

Nothing in this package imports Blender. Submodules are imported on demand
(``from skybake.core.medium import presets``) so that ``import skybake.core`` stays
cheap; colour-science and OpenEXR load only when a module needs them.
"""

__version__ = "0.1.0"
#: Raised when the same bake request gives other pixels (a model, table, colour or
#: output change). A saved sky is re-baked when it changes; a new package
#: version alone re-bakes nothing. 2: bruneton08 reads orders >= 2 at a fixed
#: azimuth from the sun (``models.bruneton08.azimuth``; its tables are unchanged),
#: and an elevated camera's low sky in twilight is integrated row by row. 3: the
#: twilight orders >= 2 of bruneton08's tables (their engine version 8).
ENGINE_VERSION = 3

#: The subpackages, by the stages of a bake from the top down, then the leaf helpers.
__all__ = ["cli", "batch", "pipeline", "nightlight", "models", "medium", "astro", "colour",
           "images", "cache", "compat", "equirect", "fileio", "geometry", "progress"]

from . import _old_paths  # noqa: E402  (the finder of the 0.1 module paths)

_old_paths.install(__name__)


def __getattr__(name):
    # Lazy submodule access: ``skybake.core.medium`` works without an explicit import.
    if name in __all__:
        import importlib
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'skybake.core' has no attribute {name!r}")
