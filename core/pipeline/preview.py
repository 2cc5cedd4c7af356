"""A fast, approximate stand-in for a preview whose exact tables are not at hand.

A bruneton08 bake of an atmosphere outside the turbidity atlas, or of a
camera above the ground, first runs the orders >= 2 precompute (4-20 s on two
cores). A live preview of such a bake can instead come from ``hillaire20``
([Hillaire20]: its transmittance and multiple-scattering LUTs cost 1-2 s,
each sky then tens of ms), while the exact tables are computed by the
full-size bake that follows. The stand-in is approximate -- tens of per
cent in haze, where the paper's isotropic orders >= 2 are weak -- so whoever
shows it must say so, and a final render must wait for the exact sky.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

from .request import BakeRequest

if TYPE_CHECKING:
    from .bake import BakeResult

__all__ = ["STAND_IN_MODEL", "bake_preview", "stand_in"]

#: The model a stand-in preview is baked with.
STAND_IN_MODEL = "hillaire20"
#: Cache statuses of a plan whose tables would be computed by the bake.
_COMPUTED = ("miss", "disabled")


def stand_in(request: BakeRequest) -> BakeRequest | None:
    """The ``hillaire20`` request of the same scene, size and outputs when a bake
    of ``request`` would compute its tables (not in memory, on disk or in the
    atlas); None when the tables are at hand, the request's model is not
    bruneton08, or hillaire20's plan refuses the request (an atmosphere whose
    f_ms exceeds its ``max_f_ms``). Builds no model: only plans."""
    if request.model != "bruneton08":
        return None
    from .plan import plan as make_plan
    try:
        if make_plan(request, probe_cache=True).cache.status not in _COMPUTED:
            return None
        fast = dataclasses.replace(request, model=STAND_IN_MODEL, model_options={})
        make_plan(fast, probe_cache=True)       # the key: hillaire20 checks f_ms there
    except ValueError:
        return None
    return fast


def bake_preview(request: BakeRequest,
                 progress: Callable[[float, str], None] | None = None) -> BakeResult:
    """A preview bake of ``request``: by its :func:`stand_in` where there is one
    (the result's ``plan.model`` then says so), else ``request`` itself; a
    stand-in that fails (UnsupportedCase) falls back to the exact bake."""
    from .bake import bake
    fast = stand_in(request)
    if fast is not None:
        try:
            return bake(fast, progress=progress)
        except ValueError:
            pass
    return bake(request, progress=progress)
