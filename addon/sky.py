"""The sky a scene's world shows, and whether it is the one its settings want.

Every Skybake image carries, as the custom property ``skybake_baked``, what
it was baked from: the settings key (:func:`settings_key`), its size, and
whether it is a live preview. Comparing that record with the scene's
settings (:func:`skybake.addon.live.sky_state`) says whether the sky is
current, a preview, or stale; the record is saved with the file, so a render
farm with Skybake installed knows it too. Images without a key (baked by
``blender -c skybake assign``, which bakes its own arguments, not the
panel's) are shown as they are and never re-baked by a render.

:func:`assign_result` is the one way a bake result reaches the world: the
world's Skybake image reloaded in place, the world's one group node
(:mod:`.world`), the record and the exposure meter, and the Skybake Sun and
Moon.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import TYPE_CHECKING

import bpy

from . import live, meter, request, sun_lamp, world

if TYPE_CHECKING:
    from ..core.pipeline.bake import BakeResult

RECORD_KEY = "skybake_baked"
SOURCE_COMMAND_LINE = "command line"


def settings_key(scene: bpy.types.Scene) -> str:
    """A digest of every setting that changes the baked texture except its
    size: place, time, atmosphere (a user preset's file time too), model,
    ground, sun disc, exposure, the file's working space, the night
    switches, the core's :data:`~skybake.core.ENGINE_VERSION` and the
    Bruneton tables' engine version (what changes the pixels; not the
    package version, so another Skybake release on a farm leaves a saved
    sky as it is). The north offset is not in it: the world's Mapping turns
    north without a bake."""
    from .. import core
    from ..core.models.bruneton08 import tables
    s = scene.skybake
    user_preset = ""
    if s.preset_name.startswith("user:"):
        try:
            user_preset = str(os.stat(request.preset_argument(s.preset_name)).st_mtime_ns)
        except (OSError, ValueError):
            user_preset = "missing"
    values = [
        ["engine", core.ENGINE_VERSION, tables.ENGINE_VERSION],
        s.preset_name, user_preset, s.model_name,
        s.latitude, s.longitude, s.elevation, s.altitude,
        s.year, s.month, s.day, s.time, s.utc_offset, s.daylight_saving,
        s.time_zone_mode, s.time_zone_name,
        s.turbidity if s.use_turbidity else None,
        s.ground_albedo if s.use_ground_albedo else None,
        s.ground, s.sun_disc, s.exposure, request.working_space(),
        s.night_sky, s.stars, s.moon, s.moon_disc,
    ]
    # -- Daylighting (addon/daylight.py) --
    from . import daylight
    extra = daylight.settings_values(scene)
    if extra:                       # none for the physical models: their keys unchanged
        values.append(extra)
    # -- end Daylighting --
    return hashlib.sha256(json.dumps(values).encode()).hexdigest()[:16]


def target(scene: bpy.types.Scene) -> live.Target:
    """What the scene's settings want (:class:`.live.Target`)."""
    s = scene.skybake
    return live.Target(settings_key(scene), int(s.width), int(s.height))


def record(image: bpy.types.Image, baked: live.Target | None, width: int = 0, height: int = 0,
           preview: bool = False, source: str = "", approximate: bool = False) -> None:
    """Write what ``image`` was baked from (``baked`` None: not from the
    panel's settings; ``source`` says from what; ``approximate``: a preview
    by the fast stand-in model, ``core.pipeline.preview``)."""
    image[RECORD_KEY] = {"key": baked.key if baked is not None else "",
                         "width": int(width), "height": int(height),
                         "preview": bool(preview), "source": source,
                         "approximate": bool(approximate)}


def shown(world_: bpy.types.World | None) -> live.Shown | None:
    """What the world's Skybake sky was baked from; None if the world shows
    no Skybake sky. A sky without a record has the key
    :data:`.live.UNMANAGED`; one whose file is gone, :data:`.live.MISSING`."""
    image = world.current_image(world_)
    if image is None:
        return None
    rec = image.get(RECORD_KEY)
    rec = rec.to_dict() if hasattr(rec, "to_dict") else (rec or {})
    w, h = int(rec.get("width", 0)), int(rec.get("height", 0))
    if not rec.get("key"):
        return live.Shown(live.UNMANAGED, w, h)
    if image.packed_file is None and not os.path.exists(bpy.path.abspath(image.filepath)):
        return live.Shown(live.MISSING, w, h)
    return live.Shown(str(rec["key"]), w, h, bool(rec.get("preview", False)),
                      bool(rec.get("approximate", False)))


def state(scene: bpy.types.Scene) -> str:
    """:func:`.live.sky_state` of the scene's world."""
    return live.sky_state(target(scene), shown(scene.world))


def is_locked(scene: bpy.types.Scene) -> bool:
    """Whether the scene's sky is locked (*Lock Sky*): never re-baked."""
    return bool(getattr(scene.skybake, "lock_sky", False))


def locked_problem(scene: bpy.types.Scene) -> str | None:
    """The one-line message for a locked sky whose image file is missing
    (not packed), or None."""
    if not is_locked(scene):
        return None
    image = world.current_image(scene.world)
    if image is None or image.packed_file is not None:
        return None
    path = os.path.normpath(bpy.path.abspath(image.filepath, library=image.library))
    if os.path.exists(path):
        return None
    return (f"Skybake: the locked sky of scene {scene.name!r} has no file: {path} is missing; "
            f"the sky is left as it is and nothing is baked (put the file back, or unlock "
            f"the sky to bake a new one)")


def refuse_locked(scene: bpy.types.Scene) -> None:
    """ValueError if the scene's sky is locked (a bake would replace it)."""
    if is_locked(scene):
        raise ValueError(f"the sky of scene {scene.name!r} is locked (Lock Sky is on): "
                         f"unlock it to bake a new one")


def needs_bake(scene: bpy.types.Scene) -> bool:
    """Whether a render of ``scene`` must bake first: its world shows a
    Skybake sky baked from the panel's settings, it is not current and not
    locked."""
    if is_locked(scene):
        return False
    sh = shown(scene.world)
    if sh is None or sh.key == live.UNMANAGED:
        return False
    return live.sky_state(target(scene), sh) != live.CURRENT


def assign_result(scene: bpy.types.Scene, result: BakeResult, colorspace: str, *,
                  baked: live.Target | None, preview: bool = False, pack: bool = False,
                  source: str = "", sync_sun: bool | None = None,
                  sync_moon: bool | None = None, why: str = "",
                  approximate: bool = False) -> bpy.types.Image:
    """Show a core bake result as the scene's world and update the Skybake
    Sun and Moon (``sync_sun``, ``sync_moon``; None: as the settings say).
    The world's Skybake image is reloaded in place and its one group node
    kept; ``baked`` is recorded on the image (:func:`record`), and so is
    its exposure meter (:func:`.meter.record`); ``pack`` packs the texture
    into the file, as does a sky that was packed before. The written file is
    noted in its folder's manifest (:func:`.sky_files.note_written`; ``why``:
    what baked it); ``approximate``: a preview by the stand-in model. ValueError
    if the sky is locked."""
    from . import sky_files
    refuse_locked(scene)
    s = scene.skybake
    old = world.current_image(scene.world)
    pack = pack or (old is not None and old.packed_file is not None
                    and world.is_ours(old, world.ROLE_IMAGE))
    image = world.load_image(result.exr_path, world.ROLE_IMAGE, colorspace=colorspace,
                             reuse=old)
    if not preview:
        sky_files.note_written(result.exr_path, why or "bake")
    if pack:
        image.pack()
    height, width = result.image.shape[:2] if result.image is not None else (0, 0)
    record(image, baked, width, height, preview, source, approximate and preview)
    meter.record(image, [result])
    world.assign(scene, image, s.north_offset)
    if s.sync_sun if sync_sun is None else sync_sun:
        sun_lamp.sync(scene, result.sun, s.north_offset)
    if s.sync_moon if sync_moon is None else sync_moon:
        sun_lamp.sync_moon(scene, result, s.north_offset)
    return image
