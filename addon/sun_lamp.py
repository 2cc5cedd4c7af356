"""Skybake's two lamps, the Skybake Sun and the Skybake Moon: Blender Sun
lamps with direction, irradiance, colour and angular size.

A Blender Sun lamp shines along its object's local -Z axis, and its
``energy`` is the irradiance (W/m^2) on a surface facing it. The light comes
*from* the body, so the lamp's -Z axis points along -d for the unit vector d
towards it (world frame: +Z up, +Y north, +X east, north offset applied).
Both lamps take the core's values as they are (docs/design.md, "Units and
frames"): strength = the body's illuminance after atmospheric transmittance
on a surface facing it, in lux / 683 lm W^-1 ("Blender watts", the texture's
scale), times 2^exposure_ev; colour of luminance 1; angle = the angular
diameter (the Sun's from the atmosphere preset, 0.545 deg unless it says
otherwise; the Moon's from its distance, about 0.5 deg). A full Moon high
up, about 0.25 lx, is a Skybake Moon of about 3.7e-4 W/m^2.
:func:`apply` is the one place that aims and sets such a lamp: the two
lamps, their time-lapse keyframes (:mod:`.timelapse`) and the temporary
lamp of the comparisons.

Each lamp is found by its role (custom property ``skybake`` = ``"sun"`` or
``"moon"`` on object and light, :class:`Kind`), never by name, so the
user's own lights are never touched. The parameters of the last bake are
kept on the light datablock (``skybake_sun`` / ``skybake_moon``: geographic
elevation/azimuth in degrees, irradiance, colour, angle) so that a later
north-offset change turns it without re-baking.

The Skybake Moon is made when a bake has the Moon's lamp (the night sky
and its Moon on, the Moon above the horizon). A later bake without it (the
Moon set, or the night sky off) gives it strength 0 and hides it in
viewport and render (unhidden again by a bake that has it, unless it was
hidden before Skybake hid it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import bpy
import mathutils

from .world import TAG

if TYPE_CHECKING:
    from ..core.bake import BakeResult, SunLamp


@dataclasses.dataclass(frozen=True)
class Kind:
    """One of Skybake's lamps: its ``role`` (the ``skybake`` custom property
    of its object and light), the ``name`` a new one gets and the key of
    its parameters on the light."""
    role: str
    name: str
    params_key: str


SUN = Kind("sun", "Skybake Sun", "skybake_sun")
MOON = Kind("moon", "Skybake Moon", "skybake_moon")
KINDS = (SUN, MOON)
_ROLES = frozenset(kind.role for kind in KINDS)
#: Object custom property: Skybake hid this lamp (its body is below the horizon).
HIDDEN_KEY = "skybake_hidden"


def find_lamp(scene: bpy.types.Scene, kind: Kind = SUN) -> bpy.types.Object | None:
    """The scene's lamp of ``kind`` (each scene has its own), or None."""
    for ob in scene.objects:
        if ob.get(TAG) == kind.role and ob.type == 'LIGHT' and ob.data is not None \
                and ob.data.type == 'SUN':
            return ob
    return None


def ensure_lamp(scene: bpy.types.Scene, kind: Kind = SUN) -> bpy.types.Object:
    """The scene's lamp of ``kind``, created in the scene's master collection if needed."""
    ob = find_lamp(scene, kind)
    if ob is None:
        light = bpy.data.lights.new(kind.name, type='SUN')
        light[TAG] = kind.role
        ob = bpy.data.objects.new(kind.name, light)
        ob[TAG] = kind.role
        ob.location = (0.0, 0.0, 10.0)
        ob.rotation_mode = 'XYZ'
        scene.collection.objects.link(ob)
    return ob


def rotation_for(direction: Sequence[float],
                 previous: mathutils.Euler | None = None) -> mathutils.Euler:
    """Euler XYZ rotation whose local -Z points along -direction (light coming
    from ``direction``), local +Y leaning to world +Z; compatible with
    ``previous`` (no 360 deg flips between keyframes)."""
    d = mathutils.Vector(tuple(float(c) for c in direction))
    if d.length == 0.0:
        raise ValueError("lamp direction must be a non-zero vector")
    quat = (-d).to_track_quat('-Z', 'Y')
    return quat.to_euler('XYZ', previous) if previous is not None else quat.to_euler('XYZ')


def world_direction(elevation_deg: float, azimuth_deg: float,
                    north_offset_deg: float) -> tuple[float, float, float]:
    """Unit vector towards the body in the world frame
    (:func:`skybake.core.sun.direction_from_angles`)."""
    from ..core import sun
    d = sun.direction_from_angles(elevation_deg, azimuth_deg, north_offset_deg)
    x, y, z = (float(c) for c in d)
    return x, y, z


def apply(ob: bpy.types.Object, *, elevation_deg: float, azimuth_deg: float,
          north_offset_deg: float, irradiance_w_m2: float, color: Sequence[float],
          angle_rad: float, previous_rotation: mathutils.Euler | None = None,
          kind: Kind = SUN) -> bpy.types.Object:
    """Aim the Sun lamp object ``ob`` at the body (geographic elevation and
    azimuth in degrees, turned by the north offset) and set its energy
    (W/m^2), colour and angular diameter (rad); the values are kept on the
    light under ``kind.params_key``. ``previous_rotation``: see
    :func:`rotation_for`."""
    light = ob.data
    ob.rotation_mode = 'XYZ'
    ob.rotation_euler = rotation_for(world_direction(elevation_deg, azimuth_deg, north_offset_deg),
                                     previous_rotation)
    light.energy = max(0.0, float(irradiance_w_m2))
    if hasattr(light, "use_temperature"):
        light.use_temperature = False
    light.color = tuple(max(0.0, float(c)) for c in color[:3])
    light.angle = float(angle_rad)
    light[kind.params_key] = {
        "elevation_deg": float(elevation_deg), "azimuth_deg": float(azimuth_deg),
        "irradiance_w_m2": float(irradiance_w_m2), "color": [float(c) for c in color[:3]],
        "angle_rad": float(angle_rad),
    }
    return ob


def lamp_values(lamp: SunLamp) -> dict[str, Any]:
    """:func:`apply`'s values of a core lamp (:class:`skybake.core.bake.SunLamp`
    or its Moon lamp): geographic elevation and azimuth, strength (already
    times 2^exposure_ev, like the texture; 0 when the disc is in the
    texture), colour and angle."""
    return dict(elevation_deg=lamp.elevation_deg, azimuth_deg=lamp.azimuth_deg,
                irradiance_w_m2=float(lamp.irradiance_w_m2), color=tuple(lamp.color),
                angle_rad=lamp.angle_rad)


def moon_values(result: BakeResult) -> tuple[dict[str, Any] | None, bool]:
    """``(values, shown)`` of the Skybake Moon for a core bake result:
    its Moon lamp's :func:`lamp_values` and True; with the Moon's lamp left
    out (the Moon below the horizon), the Moon's place with strength 0 and
    False; without a Moon in the bake (night sky or Moon off, a sun given
    by angles), None and False."""
    if result.moon is not None:
        return lamp_values(result.moon), True
    m = getattr(getattr(result.plan, "night", None), "moon", None)
    if m is None:
        return None, False
    return dict(elevation_deg=float(m.elevation_deg), azimuth_deg=float(m.azimuth_deg),
                irradiance_w_m2=0.0, color=(1.0, 1.0, 1.0),
                angle_rad=2.0 * math.radians(float(m.semi_diameter_deg))), False


def set_shown(ob: bpy.types.Object, shown: bool) -> None:
    """Show or hide a lamp in viewport and render. Skybake unhides only a
    lamp it hid itself (:data:`HIDDEN_KEY`)."""
    if not shown:
        if not (ob.hide_render or ob.hide_viewport):
            ob[HIDDEN_KEY] = True
        ob.hide_render = ob.hide_viewport = True
    elif ob.get(HIDDEN_KEY):
        ob.hide_render = ob.hide_viewport = False
        del ob[HIDDEN_KEY]


def is_animated(ob: bpy.types.Object) -> bool:
    """Whether the lamp object has keyframes (a time-lapse)."""
    ad = ob.animation_data
    return ad is not None and ad.action is not None


def apply_north_offset(scene: bpy.types.Scene, north_offset_deg: float) -> list[str]:
    """Turn the scene's static Skybake Sun and Moon to a new north offset
    (keyframed lamps are left alone: re-run the time-lapse). Returns the
    roles of the lamps that turned."""
    turned = []
    for kind in KINDS:
        ob = find_lamp(scene, kind)
        if ob is None or ob.data is None or is_animated(ob):
            continue
        params = ob.data.get(kind.params_key)
        if not params:
            continue
        ob.rotation_euler = rotation_for(
            world_direction(params["elevation_deg"], params["azimuth_deg"], north_offset_deg),
            ob.rotation_euler)
        turned.append(kind.role)
    return turned


def sync(scene: bpy.types.Scene, sun: SunLamp, north_offset_deg: float) -> bpy.types.Object:
    """Create or update the (static) Skybake Sun from a core bake result's
    ``sun`` (:func:`lamp_values`; bakes use north offset 0, the geographic
    frame). Keyframes of an earlier time-lapse are removed."""
    ob = ensure_lamp(scene, SUN)
    clear_animation(ob)
    return apply(ob, north_offset_deg=north_offset_deg, **lamp_values(sun))


def sync_moon(scene: bpy.types.Scene, result: BakeResult,
              north_offset_deg: float) -> bpy.types.Object | None:
    """Create, update or hide the (static) Skybake Moon for a core bake
    result (:func:`moon_values`). A bake without the Moon's lamp makes no
    lamp; an existing one gets strength 0 and is hidden. Keyframes of an
    earlier time-lapse are removed. Returns the lamp, or None."""
    values, shown = moon_values(result)
    ob = find_lamp(scene, MOON)
    if ob is None and not shown:
        return None
    ob = ensure_lamp(scene, MOON)
    clear_animation(ob)
    if values is None:
        ob.data.energy = 0.0
    else:
        apply(ob, north_offset_deg=north_offset_deg, kind=MOON, **values)
    set_shown(ob, shown)
    return ob


def remove(ob: bpy.types.Object) -> None:
    """Delete one Skybake lamp object, its keyframes and (unused) light."""
    light = ob.data
    clear_animation(ob)
    bpy.data.objects.remove(ob)
    if light is not None and light.users == 0 and light.get(TAG) in _ROLES:
        bpy.data.lights.remove(light)


def clear_animation(ob: bpy.types.Object) -> None:
    """Drop the time-lapse keyframes (Skybake's actions) of the lamp and its light."""
    for idblock in (ob, ob.data):
        if idblock is None or idblock.animation_data is None:
            continue
        action = idblock.animation_data.action
        idblock.animation_data_clear()
        if action is not None and action.get(TAG) and action.users == 0:
            bpy.data.actions.remove(action)


def remove_all() -> None:
    """Delete every Skybake Sun and Moon object, its light data and their actions."""
    for ob in [ob for ob in bpy.data.objects if ob.get(TAG) in _ROLES]:
        remove(ob)
    for light in [li for li in bpy.data.lights if li.get(TAG) in _ROLES and li.users == 0]:
        bpy.data.lights.remove(light)
    for action in [a for a in bpy.data.actions if a.get(TAG) and a.users == 0]:
        bpy.data.actions.remove(action)
