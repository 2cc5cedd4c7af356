"""The Skybake extension in real Blender (bpy 5.0.1), installed from its zip.

Layout: the pure-Python parts (coordinate parsing, clock, contact sheets)
are tested in-process. Everything that needs Blender runs in *one* fresh
Python subprocess (``SCENARIO`` below): with BLENDER_USER_EXTENSIONS /
_CONFIG / _SCRIPTS pointing into a temporary folder *before* bpy is
imported, it installs the zip built by tools/build_extension.py (no
wheels), enables it, drives the operators as a user would (background
mode: synchronous) and writes what it measured to a JSON file, which the
``blender`` tests below check one claim each (tests/helpers/addon_scenario.py). The
repository is *not* on
the subprocess's sys.path, so the extension must work as installed
(``bl_ext.*`` package, relative imports only), and colour-science, scipy,
Pillow, pvlib, imageio and the OpenEXR bindings are made unimportable first
(tests/helpers/blocked_imports.py), as they are in Blender: the scenario is the
proof that the zip needs nothing Blender does not ship.

Renders are tiny Cycles CPU renders; the sky model is Preetham 1999 (the
fastest physical model here; turbidity 2.5, as its fit requires T >= 1.7).
"""

from __future__ import annotations

import importlib.util
import math
import os

import addon_scenario
import numpy as np
import pytest
import repo_paths

ROOT = repo_paths.ROOT

# addon/geo.py is pure Python (no bpy): load it by path, without the add-on.
_spec = importlib.util.spec_from_file_location("_skybake_addon_geo",
                                               os.path.join(ROOT, "addon", "geo.py"))
geo = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(geo)


# ---------------------------------------------------------------------------
# Pure Python: coordinates and clock (addon/geo.py)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, lat, lon", [
    ("48.8584, 2.2945", 48.8584, 2.2945),
    ("48.8584 2.2945", 48.8584, 2.2945),
    ("-33.8568;151.2153", -33.8568, 151.2153),
    ("48.8584\u00b0 N, 2.2945\u00b0 E", 48.8584, 2.2945),
    ("40.7128\u00b0 N, 74.0060\u00b0 W", 40.7128, -74.0060),
    ("S 33.8568, E 151.2153", -33.8568, 151.2153),
    ("2.2945E 48.8584N", 48.8584, 2.2945),                     # letters decide the order
    ("48\u00b051'30\"N 2\u00b017'40\"E", 48 + 51 / 60 + 30 / 3600, 2 + 17 / 60 + 40 / 3600),
    ("48\u00b051\u203230\u2033N 2\u00b017\u203240\u2033E", 48 + 51 / 60 + 30 / 3600,
     2 + 17 / 60 + 40 / 3600),
    ("https://www.google.com/maps/@48.8584,2.2945,17z", 48.8584, 2.2945),
])
def test_parse_coordinates(text, lat, lon):
    got = geo.parse_coordinates(text)
    assert got == pytest.approx((lat, lon), abs=1e-12)


@pytest.mark.parametrize("text, word", [
    ("", "no coordinates"), ("91, 2", "latitude 91"), ("10, 181", "longitude 181"),
    ("abc", "cannot read"), ("48.8N, 2.2N", "two latitudes"), ("48 61 0 2 0 0", "minutes"),
    ("-48.8 S, 2", "minus sign"),
])
def test_parse_coordinates_rejects(text, word):
    with pytest.raises(ValueError, match=word):
        geo.parse_coordinates(text)


def test_dms_and_decimal_agree():
    # 48 deg 30' is 48.5 deg exactly; the sign comes from the hemisphere.
    assert geo.parse_coordinates("48\u00b030'S, 2\u00b030'W") == (-48.5, -2.5)


def test_local_datetime_offsets():
    import datetime as dt
    a = geo.local_datetime(2025, 6, 21, 14.5, 1.0, True)     # CEST = UTC+2
    assert a.utcoffset() == dt.timedelta(hours=2)
    assert a.astimezone(dt.UTC) == dt.datetime(2025, 6, 21, 12, 30, tzinfo=dt.UTC)
    b = geo.local_datetime(2025, 6, 21, 14.5, 2.0, False)    # the same instant
    assert a == b
    assert geo.local_datetime(2025, 12, 31, 24.0, 0.0) == \
        dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
    with pytest.raises(ValueError, match=r"day 30 out of range \[1, 28\]"):
        geo.local_datetime(2025, 2, 30, 12.0)
    with pytest.raises(ValueError, match="UTC offset"):
        geo.time_zone(15.0)


# ---------------------------------------------------------------------------
# Pure numpy: core/images/contact_sheet.py
# ---------------------------------------------------------------------------

def test_contact_sheet_layout_and_labels():
    from skybake.core.images import contact_sheet as cs
    colours = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0), (0, 255, 255)]
    images = [np.broadcast_to(np.array(c, np.uint8), (10 + 2 * k, 20, 3))
              for k, c in enumerate(colours)]
    pad, lab = 4, 12
    sheet = cs.contact_sheet(images, ["a", "b", "", "d", "e"], columns=3, padding_px=pad,
                             label_px=lab, background=(0, 0, 0))
    cell_h, cell_w = 18, 20                     # the largest image sets the cell
    assert sheet.shape == (pad + 2 * (cell_h + lab + pad), pad + 3 * (cell_w + pad), 3)
    for k, c in enumerate(colours):
        r, col = divmod(k, 3)
        y = pad + r * (cell_h + lab + pad) + cell_h // 2
        x = pad + col * (cell_w + pad) + cell_w // 2
        assert tuple(sheet[y, x]) == c          # centred in its cell, row-major order
        strip = sheet[y - cell_h // 2 + cell_h: y - cell_h // 2 + cell_h + lab,
                      x - cell_w // 2: x + cell_w // 2]
        assert (strip.max() > 0) == (k != 2)    # text drawn only where there is a label


def test_contact_sheet_float_input_and_png_roundtrip(tmp_path):
    from PIL import Image

    from skybake.core.images import contact_sheet as cs
    grey = np.full((8, 8), 0.5)
    sheet = cs.make_contact_sheet(tmp_path / "s.png", [grey, np.ones((8, 8, 4))], ["", ""],
                                  columns=2, padding_px=0, label_px=0)
    assert sheet.shape == (8, 16, 3)
    assert (sheet[:, :8] == 128).all() and (sheet[:, 8:] == 255).all()   # 0.5 * 255 rounds to 128
    with Image.open(tmp_path / "s.png") as im:
        assert np.array_equal(np.asarray(im), sheet)
    assert os.listdir(tmp_path) == ["s.png"]      # atomic: no temporary left


@pytest.mark.parametrize("kwargs, word", [
    (dict(images=[], labels=[]), "at least one"),
    (dict(images=[np.zeros((2, 2, 3))], labels=["a", "b"]), "labels"),
    (dict(images=[np.full((2, 2, 3), np.nan)], labels=["a"]), "non-finite"),
    (dict(images=[np.zeros((2, 2, 3))], labels=["a"], columns=2), "columns"),
    (dict(images=[np.zeros((2, 2, 2))], labels=["a"]), "shape"),
])
def test_contact_sheet_rejects(kwargs, word):
    from skybake.core.images import contact_sheet as cs
    with pytest.raises(ValueError, match=word):
        cs.contact_sheet(**kwargs)


# ---------------------------------------------------------------------------
# Blender: one scenario in a subprocess
# ---------------------------------------------------------------------------

SCENARIO = addon_scenario.script(r'''

    scene = bu.new_scene()            # empty file, Cycles, Standard view
    bu.configure_cycles(scene, 32, 32, samples=4)
    # The user's own world nodes: a coloured Background and an unrelated node.
    tree = scene.world.node_tree
    user_bg = bu.world_background(scene.world)
    user_bg.name = "User Background"
    user_bg.inputs["Color"].default_value = (0.2, 0.3, 0.4, 1.0)
    note = tree.nodes.new("ShaderNodeValue")
    note.name = "User Value"
    note.outputs[0].default_value = 0.625

    # A grey plane tilted 45 deg towards the evening sun (WNW), seen by a camera.
    me = bpy.data.meshes.new("Plane")
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    mat = bpy.data.materials.new("Grey")
    bsdf = bu.shader_tree(mat).nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1)
    bsdf.inputs["Roughness"].default_value = 1.0
    me.materials.append(mat)
    plane = bpy.data.objects.new("Plane", me)
    scene.collection.objects.link(plane)
    plane.scale = (5, 5, 5)
    az = math.radians(300.0)
    normal = (math.cos(math.radians(45)) * math.sin(az), math.cos(math.radians(45)) * math.cos(az),
              math.sin(math.radians(45)))
    bu.aim(plane, tuple(-c for c in normal))       # local +Z (face normal) along `normal`
    cam = bu.add_camera(scene, direction=tuple(-c for c in normal), fov_rad=math.radians(30),
                        location=tuple(3 * c for c in normal))

    s = scene.skybake
    s.coordinates = "48.8584, 2.2945"
    R["coords"] = [s.latitude, s.longitude]
    s.coordinates = "48\u00b051'30\"N 2\u00b017'40\"E"
    R["coords_dms"] = [s.latitude, s.longitude]
    s.year, s.month, s.day = 2025, 6, 21
    s.utc_offset, s.daylight_saving = 1.0, True
    s.model = "preetham99"
    s.use_turbidity, s.turbidity = True, 2.5
    s.width, s.height = 128, 64
    s.output_dir = os.path.join(BASE, "out") + os.sep
    R["model_enum"] = s.model
    s.time = 12.0
    R["readout"] = ui.sun_readout(s)

    def render_mean(name):
        px, _ = bu_render(scene, os.path.join(BASE, name + ".exr"))
        return [float(v) for v in px[..., :3].reshape(-1, 3).mean(axis=0)]

    def bu_render(sc, path):
        st = sc.render.image_settings
        st.file_format, st.color_mode, st.color_depth = "OPEN_EXR", "RGBA", "32"
        sc.render.use_file_extension = False
        sc.render.filepath = path
        bpy.ops.render.render(write_still=True, scene=sc.name)
        return exr.read_exr(path)

    mark('0')
    # 0. The panels draw (with a recording stand-in for the UI layout: every
    #    property and operator they name must exist) in both places.
    problems, seen = [], {"props": 0, "ops": 0}

    LAYOUT_RNA = bpy.types.UILayout.bl_rna

    class Layout:
        # Every call must be a UILayout function with parameters it has;
        # every attribute set must be a UILayout property.
        def __getattr__(self, name):
            fn = LAYOUT_RNA.functions.get(name)
            if fn is None:
                problems.append(f"UILayout has no function {name!r}")
            params = {p.identifier for p in fn.parameters} if fn else set()
            def call(*a, **kw):
                bad = set(kw) - params
                if bad:
                    problems.append(f"UILayout.{name} has no parameter(s) {sorted(bad)}")
                return self
            return call
        def __setattr__(self, name, value):
            if name not in LAYOUT_RNA.properties:
                problems.append(f"UILayout has no property {name!r}")
        def prop(self, data, attr, **kw):
            seen["props"] += 1
            if attr not in data.bl_rna.properties:
                problems.append(f"prop {attr!r} not on {data}")
            return self.__getattr__("prop")(data, attr, **kw)
        def operator(self, idname, **kw):
            seen["ops"] += 1
            mod_, name = idname.split(".")
            try:
                getattr(getattr(bpy.ops, mod_), name).get_rna_type()
            except (AttributeError, KeyError) as ex:
                problems.append(f"operator {idname}: {ex}")
            return self.__getattr__("operator")(idname, **kw)

    class Fake:
        layout = Layout()

    def draw_all():
        for cls in ui.classes:
            try:
                cls.draw(Fake(), bpy.context)
                if hasattr(cls, "draw_header_preset"):
                    cls.draw_header_preset(Fake(), bpy.context)
            except Exception as ex:
                problems.append(f"{cls.__name__}: {type(ex).__name__}: {ex}")
    draw_all()
    R["panels"] = sorted((c.bl_space_type, c.bl_label) for c in ui.classes
                         if getattr(c, "bl_parent_id", "") == "")
    R["panel_tab"] = sorted({getattr(c, "bl_category", "") for c in ui.classes
                             if c.bl_space_type == "VIEW_3D"})
    R["panel_context"] = sorted({getattr(c, "bl_context", "") for c in ui.classes
                                 if c.bl_space_type == "PROPERTIES"})

    mark('1')
    # 1. Bad input is reported, not raised as a traceback; nothing is created.
    s.day = 31; s.month = 6
    R["bad_date"] = run_op(bpy.ops.skybake.bake)
    R["bad_date_made_group"] = bool(world_mod.find_groups())
    s.day = 21

    mark('2')
    # 2. Noon with the sun disc in the texture: lamp direction vs texture argmax.
    s.time = 13.8
    s.sun_disc = True
    R["bake_disc"] = run_op(bpy.ops.skybake.bake)
    img = world_mod.find_images(world_mod.ROLE_IMAGE)[0]
    R["image_colorspace"] = img.colorspace_settings.name
    # Blender 4.5 has no per-file working space: Linear Rec.709 always.
    R["has_working_space"] = hasattr(bpy.data, "colorspace")
    R["working_space"] = (bpy.data.colorspace.working_space if R["has_working_space"]
                          else "Linear Rec.709")
    tex, meta = exr.read_exr(bpy.path.abspath(img.filepath))
    lum = tex[..., :3].sum(axis=2)
    i, j = np.unravel_index(np.argmax(lum), lum.shape)
    tex_dir = equirect.pixel_to_direction(j + 0.5, i + 0.5, tex.shape[1], tex.shape[0])
    lamp = lamp_mod.find_lamp(scene)
    import mathutils
    def lamp_to_sun(ob):
        # Light travels along the lamp's local -Z; the sun is the other way.
        return list(ob.matrix_world.to_3x3() @ mathutils.Vector((0, 0, 1)))
    bpy.context.view_layer.update()
    R["disc_lamp_energy"] = lamp.data.energy
    R["disc_angle_tex_lamp"] = angle_deg(tex_dir, lamp_to_sun(lamp))
    R["texel_deg"] = 180.0 / tex.shape[0]
    R["meta_sun_dir"] = meta.get("skybake.sun_direction")
    R["lamp_angle"] = lamp.data.angle

    mark('3')
    # 3. Through the renderer, with a north offset: a panoramic render of the
    #    world puts the sun where the lamp comes from.
    s.north_offset = 30.0
    bpy.context.view_layer.update()
    R["lamp_sun_dir_offset"] = lamp_to_sun(lamp)
    saved_cam = scene.camera
    pano = bu.add_equirect_camera(scene)
    plane.hide_render = True
    bu.configure_cycles(scene, 128, 64, samples=1)
    px, _ = bu_render(scene, os.path.join(BASE, "pano.exr"))
    lum = px[..., :3].sum(axis=2)
    i, j = np.unravel_index(np.argmax(lum), lum.shape)
    R["pano_angle_render_lamp"] = angle_deg(
        equirect.pixel_to_direction(j + 0.5, i + 0.5, 128, 64), R["lamp_sun_dir_offset"])
    rotation = world_mod.mapping_node(scene.world).inputs["Rotation"]
    R["mapping_rotation_z"] = rotation.default_value[2]
    scene.camera = saved_cam
    bpy.data.objects.remove(pano)
    plane.hide_render = False
    s.north_offset = 0.0
    bu.configure_cycles(scene, 32, 32, samples=4)

    mark('4')
    # 4. Noon and dusk renders (disc off: the lamp is the sun).
    s.sun_disc = False
    R["bake_noon"] = run_op(bpy.ops.skybake.bake)
    R["noon_energy"] = lamp.data.energy
    R["noon_color"] = list(lamp.data.color)
    R["noon"] = render_mean("noon")
    s.time = 21.2
    R["bake_dusk"] = run_op(bpy.ops.skybake.bake)
    R["dusk_energy"] = lamp.data.energy
    R["dusk_color"] = list(lamp.data.color)
    R["dusk"] = render_mean("dusk")
    R["sync_sun"] = run_op(bpy.ops.skybake.sync_sun)
    R["bake_again"] = run_op(bpy.ops.skybake.bake)

    def ours_in_handlers():
        out = []
        for name in dir(bpy.app.handlers):
            lst = getattr(bpy.app.handlers, name)
            if isinstance(lst, list):
                out += [f"{name}: {f}" for f in lst if getattr(f, "__module__", "").startswith(MOD)]
        return out

    def census():
        t = scene.world.node_tree
        return {
            "group_nodes": sum(1 for n in t.nodes if n.bl_idname == "ShaderNodeGroup"),
            "node_groups": len(bpy.data.node_groups),
            "sun_objects": sum(1 for o in bpy.data.objects
                               if o.type == "LIGHT" and o.get("skybake") == "sun"),
            "moon_objects": [(o.hide_render, o.data.energy) for o in bpy.data.objects
                             if o.type == "LIGHT" and o.get("skybake") == "moon"],
            "light_objects": sum(1 for o in bpy.data.objects if o.type == "LIGHT"),
            "lights": len(bpy.data.lights),
            "skybake_images": len(world_mod.find_images()),
            "surface_from": t.nodes["World Output"].inputs["Surface"].links[0].from_node.name
                if t.nodes["World Output"].inputs["Surface"].is_linked else None,
            "user_nodes": sorted(n.name for n in t.nodes if n.name.startswith("User")),
            "user_value": t.nodes["User Value"].outputs[0].default_value,
            "user_bg_color": list(t.nodes["User Background"].inputs["Color"].default_value),
        }
    R["census_after_bakes"] = census()
    bpy.context.window_manager.skybake_job.running = True      # as during a bake
    draw_all()                                  # with a sky and a lamp in the scene
    bpy.context.window_manager.skybake_job.running = False
    R["ui_problems"] = problems
    R["ui_seen"] = seen

    # Worker-thread jobs (the UI path): results come back, Esc cancels.
    jobs = import_module(MOD + ".addon.jobs")
    import time as _time
    def wait(job):
        t0 = _time.time()
        while not job.done and _time.time() - t0 < 10:
            _time.sleep(0.01)
        return job
    def work(progress):
        progress(0.5, "half")
        return 42
    j = wait(jobs.start(work, "Test"))
    R["job_ok"] = [j.result, j.error is None, j.cancelled, j.snapshot()[0], j.snapshot()[1]]
    def endless(progress):
        while True:
            progress(0.1, "spinning")
            _time.sleep(0.005)
    j = jobs.start(endless, "Endless")
    R["job_busy_refused"] = False
    try:
        jobs.start(work, "Second")
    except RuntimeError:
        R["job_busy_refused"] = True
    j.cancel_event.set()
    j = wait(j)
    R["job_cancelled"] = [j.done, j.cancelled, j.result]
    def broken(progress):
        raise ValueError("sun_elevation_deg = -30 is outside the allowed range")
    j = wait(jobs.start(broken, "Broken"))
    R["job_error"] = jobs.error_text(j.error)

    mark('4b')
    # 4b. Live mode (on by default). Blender's timer is the add-on's
    #     live_bake.tick; the bpy module has no event loop, so it is called
    #     here as the timer would be (it says when it wants the next call).
    live_bake = import_module(MOD + ".addon.live_bake")
    sky_mod = import_module(MOD + ".addon.sky")
    core_bake = import_module(MOD + ".core.pipeline.bake")
    req_mod = import_module(MOD + ".addon.request")
    bpy.context.preferences.addons[MOD].preferences.live_preview_width = 32
    R["live_default"] = s.live

    def tree_ids():
        wt, g = scene.world.node_tree, world_mod.group_of(scene.world)
        return {"world": sorted((n.name, n.as_pointer()) for n in wt.nodes),
                "world_links": sorted((l.from_node.name, l.to_node.name) for l in wt.links),
                "group": sorted((n.name, n.as_pointer()) for n in g.nodes),
                "group_links": len(g.links), "group_tree": g.as_pointer(),
                "image": world_mod.current_image(scene.world).as_pointer(),
                "user_value": wt.nodes["User Value"].outputs[0].default_value,
                "user_bg": list(wt.nodes["User Background"].inputs["Color"].default_value)}

    def pump(until=None, limit=30.0):
        t0 = _time_mod.time()
        while _time_mod.time() - t0 < limit:
            delay = live_bake.tick()
            if until is not None and until():
                return True
            if delay is None:
                return until is None
            _time_mod.sleep(min(delay, 0.02))
        return False

    def reference(**over):
        return core_bake.bake(req_mod.build_request(scene, output_exr=None, **over))

    def rel_err(a, b):
        return float(np.abs(a - b).mean() / b.mean())

    before = tree_ids()
    n0 = len(live_bake.history)
    t_burst = _time_mod.time()
    for i in range(12):                 # a slider dragged: 12 events 8 ms apart
        s.time = 14.0 + 0.1 * i
        live_bake.tick()
        _time_mod.sleep(0.008)
    R["live_burst_s"] = _time_mod.time() - t_burst
    R["live_final_time"] = s.time
    R["live_timer_registered"] = bpy.app.timers.is_registered(live_bake.tick)
    R["live_pumped"] = pump()
    R["live_runs"] = list(live_bake.history)[n0:]
    R["live_state"] = sky_mod.state(scene)
    R["live_readout"] = [t for _, t in import_module(MOD + ".addon.live").readout(
        live_bake.status(scene), True)]
    core_bake.clear_model_cache()            # where a fresh bake of these settings gets tables
    R["live_tables_fresh"] = {k: str(v) for k, v in core_bake.bake(req_mod.build_request(
        scene, output_exr=None, model="bruneton08")).plan.cache.to_dict().items()}
    R["live_tree_same"] = before == tree_ids()
    img = world_mod.current_image(scene.world)
    ref = reference()
    tex = exr.read_exr(bpy.path.abspath(img.filepath))[0][..., :3]
    shown_px = np.array(img.pixels[:], np.float32).reshape(img.size[1], img.size[0], 4)[::-1]
    R["live_image"] = {"size": list(img.size), "record": img["skybake_baked"].to_dict(),
                       "images": len(world_mod.find_images()),
                       "file_err": float(np.abs(tex - ref.image[..., :3]).max()),
                       "blender_err": float(np.abs(shown_px[..., :3] - ref.image[..., :3]).max()),
                       "ref_max": float(ref.image.max()),
                       "lamp_energy": lamp.data.energy, "ref_energy": ref.sun.irradiance_w_m2}

    # A render right after the preview landed bakes the full size first;
    # one right after an edit (nothing baked yet) too.
    saved_cam = scene.camera
    pano = bu.add_equirect_camera(scene)
    plane.hide_render = True
    bu.configure_cycles(scene, 128, 64, samples=1)
    old_sky = tex
    s.time = 18.0
    R["live_preview_seen"] = pump(until=lambda: sky_mod.state(scene) == "preview")
    R["live_preview_size"] = list(world_mod.current_image(scene.world).size)
    n1 = len(live_bake.history)
    px, _ = bu_render(scene, os.path.join(BASE, "live_after_preview.exr"))
    R["render_after_preview"] = {
        "err": rel_err(px[..., :3], reference().image[..., :3]),
        "err_old": rel_err(px[..., :3], old_sky), "state": sky_mod.state(scene),
        "size": list(world_mod.current_image(scene.world).size),
        "runs": list(live_bake.history)[n1:]}
    pump()                                # the superseded live bake ends, unapplied
    R["after_render_runs"] = list(live_bake.history)[n1:]
    R["after_render_state"] = sky_mod.state(scene)
    s.time = 16.5                         # no tick: the sky is stale when F12 comes
    R["stale_before_render"] = sky_mod.state(scene)
    px, _ = bu_render(scene, os.path.join(BASE, "live_after_edit.exr"))
    R["render_after_edit"] = rel_err(px[..., :3], reference().image[..., :3])
    # An interface render runs render_pre on the render thread: it hands the
    # bake to the main thread (a timer; called here as Blender would) and waits.
    import threading
    s.time = 16.75
    done = {}
    worker = threading.Thread(target=lambda: done.setdefault("ret", live_bake.render_pre(scene)))
    worker.start()
    t0, drained = _time_mod.time(), False
    while worker.is_alive() and _time_mod.time() - t0 < 60:
        if bpy.app.timers.is_registered(live_bake._drain_calls):
            drained = True
            live_bake._drain_calls()
        _time_mod.sleep(0.005)
    worker.join(1.0)
    R["render_thread"] = {"ended": not worker.is_alive(), "woke_main": drained,
                          "state": sky_mod.state(scene),
                          "last": dict(list(live_bake.history)[-1])}

    # Animated settings: time keyed 10:00 on frame 1 and 16:00 on frame 3
    # (linear); an animation render (blender -b -a) bakes each frame's sky.
    s.time = 10.0
    scene.keyframe_insert("skybake.time", frame=1)
    s.time = 16.0
    scene.keyframe_insert("skybake.time", frame=3)
    from bpy_extras import anim_utils
    bag = anim_utils.action_get_channelbag_for_slot(scene.animation_data.action,
                                                    scene.animation_data.action_slot)
    for fc in bag.fcurves:
        for k in fc.keyframe_points:
            k.interpolation = 'LINEAR'
    saved_range = scene.frame_start, scene.frame_end, scene.frame_current
    scene.frame_start, scene.frame_end = 2, 3
    scene.render.filepath = os.path.join(BASE, "anim_####.exr")
    n2 = len(live_bake.history)
    bpy.ops.render.render(animation=True, scene=scene.name)
    anim = {}
    for f in (2, 3):
        scene.frame_set(f)
        px = exr.read_exr(os.path.join(BASE, f"anim_{f:04d}.exr"))[0][..., :3]
        anim[f] = {"time": s.time, "err": rel_err(px, reference().image[..., :3])}
    R["anim"] = anim
    R["anim_runs"] = list(live_bake.history)[n2:]
    keyed = scene.animation_data.action
    scene.animation_data_clear()
    bpy.data.actions.remove(keyed)
    scene.frame_start, scene.frame_end, _ = saved_range
    scene.frame_set(saved_range[2])
    scene.camera = saved_cam
    bpy.data.objects.remove(pano)
    plane.hide_render = False
    bu.configure_cycles(scene, 32, 32, samples=4)

    # Saving with a stale sky bakes it first (a farm without Skybake renders it).
    s.time = 17.0
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(BASE, "live.blend"), copy=True)
    R["save_state"] = sky_mod.state(scene)
    R["live_tree_same_end"] = before["group"] == tree_ids()["group"] and \
        before["world"] == tree_ids()["world"]

    mark('5')
    # 5. Time-lapse over frames 2..4, 90 min apart, ending after sunset.
    scene.frame_start, scene.frame_end = 2, 4
    s.time, s.timelapse_minutes = 18.5, 90.0
    R["timelapse"] = run_op(bpy.ops.skybake.timelapse)
    seq = world_mod.find_images(world_mod.ROLE_SEQUENCE)
    R["seq_source"] = seq[0].source if seq else None
    seq_dir = os.path.dirname(bpy.path.abspath(seq[0].filepath)) if seq else ""
    R["seq_files"] = sorted(os.listdir(seq_dir)) if seq else []
    R["texture_image_is_sequence"] = (world_mod.texture_node(scene.world).image
                                      == (seq[0] if seq else None))
    frames = {}
    for f in (2, 4):
        scene.frame_set(f)
        frames[f] = {"energy": lamp.data.energy, "sun_dir": lamp_to_sun(lamp),
                     "mean": render_mean(f"frame{f}")}
    R["frames"] = frames
    # Which baked file does each frame show? Render the world with the
    # panoramic camera (pixel centres = texel centres) and compare with
    # every file: err[f][k] = mean |render(f) - file k| / mean(file k).
    files = [exr.read_exr(os.path.join(seq_dir, n))[0][..., :3]
             for n in R["seq_files"] if n.endswith(".exr")]
    saved_cam = scene.camera
    pano = bu.add_equirect_camera(scene)
    plane.hide_render = True
    bu.configure_cycles(scene, 128, 64, samples=1)
    err = []
    for f in (2, 3, 4):
        scene.frame_set(f)
        px, _ = bu_render(scene, os.path.join(BASE, f"pano_frame{f}.exr"))
        err.append([float(np.abs(px[..., :3] - t).mean() / t.mean()) for t in files])
    R["frame_file_error"] = err
    scene.camera = saved_cam
    bpy.data.objects.remove(pano)
    plane.hide_render = False
    bu.configure_cycles(scene, 32, 32, samples=4)
    R["lamp_action"] = lamp.animation_data is not None and lamp.animation_data.action is not None
    R["census_after_timelapse"] = census()
    R["handlers"] = ours_in_handlers()
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(BASE, "farm.blend"), copy=True)

    mark('6')
    # 6. Compare presets: one contact sheet; the scene is left as it was.
    before = (scene.world.name, scene.render.resolution_percentage, scene.render.filepath,
              scene.render.image_settings.file_format, scene.cycles.samples, lamp.hide_render,
              len(bpy.data.objects), len(bpy.data.worlds), len(bpy.data.scenes))
    s.compare_presets = {"earth", "earth-hazy"}
    s.compare_samples = 2
    s.compare_percentage = 100
    R["compare"] = run_op(bpy.ops.skybake.compare)
    after = (scene.world.name, scene.render.resolution_percentage, scene.render.filepath,
             scene.render.image_settings.file_format, scene.cycles.samples, lamp.hide_render,
             len(bpy.data.objects), len(bpy.data.worlds), len(bpy.data.scenes))
    R["compare_restored"] = before == after
    sheet = [i for i in bpy.data.images if i.get("skybake") == "compare-image"]
    R["compare_sheet"] = list(sheet[0].size) if sheet else None

    mark('6b')
    # 6b. Compare in a scene without a camera: the built-in test scene is
    #     rendered, then deleted; the file's data is as it was.
    nocam = bpy.data.scenes.new("No Camera")
    ns = nocam.skybake
    ns.coordinates = "48.8584, 2.2945"
    ns.year, ns.month, ns.day, ns.time = 2025, 6, 21, 12.0
    ns.model = "preetham99"
    ns.use_turbidity, ns.turbidity = True, 2.5
    ns.width, ns.height = 64, 32
    ns.output_dir = os.path.join(BASE, "out") + os.sep
    ns.compare_presets = {"earth"}
    ns.compare_samples = 2

    def datablocks():
        return {k: sorted(x.name for x in getattr(bpy.data, k))
                for k in ("scenes", "objects", "meshes", "materials", "cameras", "lights",
                          "worlds", "images", "node_groups")}
    before = datablocks()
    with bpy.context.temp_override(scene=nocam):
        R["nocam_compare"] = run_op(bpy.ops.skybake.compare)
    R["nocam_unchanged"] = before == datablocks()
    sheet = [i for i in bpy.data.images if i.get("skybake") == "compare-image"]
    if sheet:
        png = import_module(MOD + ".core.images.png")
        px = png.read_png(bpy.path.abspath(sheet[0].filepath))[..., :3].astype(float)
        R["nocam_sheet"] = [px.shape[1], px.shape[0]]
        panel = px[18 + 8:18 + 8 + 180, 8:8 + 320]
        R["nocam_panel"] = {"std": float(panel.std()), "top": panel[:40].mean(axis=(0, 1)).tolist(),
                            "bottom": panel[-40:].mean(axis=(0, 1)).tolist()}
    bpy.data.scenes.remove(nocam)

    mark('7')
    # 7. A scene without a world gets a "Skybake World", removed again on disable.
    #    Its sky and lamp are its own: the first scene's stay as they were.
    #    Unsaved file, default output folder: temporary folder, packed image.
    #    Another working space: the image is tagged with it.
    main_image = world_mod.current_image(scene.world)
    main_path = main_image.filepath
    #    It uses the user's own atmosphere preset (a TOML file in the user
    #    presets folder), which the Atmosphere menu lists.
    props = import_module(MOD + ".addon.properties")
    import shutil
    shutil.copy(os.path.join(os.path.dirname(os.path.dirname(core.__file__)), "presets",
                             "earth-hazy.toml"),
                os.path.join(props.user_atmosphere_dir(create=True), "my-haze.toml"))
    bare = bpy.data.scenes.new("Bare")
    R["user_preset_listed"] = "user:my-haze" in [i[0] for i in
                                                 props.preset_items(bare.skybake, None)]
    bare.skybake.preset = "user:my-haze"
    bare.skybake.model = "preetham99"
    bare.skybake.use_turbidity, bare.skybake.turbidity = True, 2.5
    bare.skybake.width, bare.skybake.height = 16, 8
    if R["has_working_space"]:
        bpy.ops.wm.set_working_color_space(working_space="Linear Rec.2020")
    with bpy.context.temp_override(scene=bare):
        R["bake_bare"] = run_op(bpy.ops.skybake.bake)
    if R["has_working_space"]:
        bpy.ops.wm.set_working_color_space(working_space="Linear Rec.709")
    R["bare_world"] = bare.world.name if bare.world else None
    bare_image = world_mod.current_image(bare.world)
    R["bare"] = {
        "own_group": world_mod.group_of(bare.world) != world_mod.group_of(scene.world),
        "own_image": bare_image != main_image,
        "own_lamp": lamp_mod.find_lamp(bare) not in (None, lamp_mod.find_lamp(scene)),
        "main_unchanged": world_mod.current_image(scene.world) == main_image
                          and main_image.filepath == main_path,
        "packed": bare_image.packed_file is not None,
        "in_tempdir": os.path.abspath(bpy.path.abspath(bare_image.filepath)).startswith(
            os.path.abspath(bpy.app.tempdir)),
        "colorspace": bare_image.colorspace_settings.name,
        "preset_name": bare.skybake.preset_name,
        "baked_preset": exr.read_exr(bpy.path.abspath(bare_image.filepath))[1].get(
            "skybake.preset"),
    }

    # 7b. "Remove Skybake Sky" on the first scene: its world is the user's again.
    R["remove"] = run_op(bpy.ops.skybake.remove)
    t = scene.world.node_tree
    R["after_remove"] = {
        "surface_from": t.nodes["World Output"].inputs["Surface"].links[0].from_node.name,
        "group_node": world_mod.group_node(scene.world) is not None,
        "lamp": lamp_mod.find_lamp(scene) is not None,
        "bare_still_has_sky": world_mod.current_image(bare.world) is not None
                              and lamp_mod.find_lamp(bare) is not None,
        "node_groups": len(world_mod.find_groups()),
    }

    mark('8')
    # 8. Blender presets of the settings.
    bpy.ops.skybake.settings_preset_add(name="Test Place")
    preset_dir = bpy.utils.user_resource("SCRIPTS", path="presets/skybake/settings")
    R["preset_files"] = sorted(os.listdir(preset_dir))
    R["preset_dir_in_base"] = os.path.abspath(preset_dir).startswith(os.path.abspath(BASE))
    s.latitude = -10.0
    bpy.ops.script.execute_preset(filepath=os.path.join(preset_dir, "Test_Place.py"),
                                  menu_idname="SKYBAKE_MT_settings_presets")
    R["preset_latitude"] = s.latitude

    mark('9')
    # 9. The command line (blender -c skybake ...), called as Blender would.
    cli = import_module(MOD + ".addon.cli_command")
    R["cli_registered"] = cli._handle is not None
    R["cli_sun"] = cli.execute(["sun", "--lat", "48.86", "--lon", "2.29",
                                "--time", "2025-06-21T12:00+02:00"])
    cli_exr = os.path.join(BASE, "cli", "sky.exr")
    R["cli_bake"] = cli.execute(["bake", "--model", "preetham99", "--turbidity", "2.5",
                                 "--width", "16", "-q", "-o", cli_exr])
    R["cli_bake_file"] = os.path.isfile(cli_exr)
    R["cli_bad"] = cli.execute(["bake", "--lat", "95", "-o", cli_exr])
    before = world_mod.current_image(bare.world).filepath
    R["cli_assign"] = cli.execute(["assign", "--scene", "Bare", "--model", "preetham99",
                                   "--turbidity", "2.5", "--width", "16", "--north-offset", "45",
                                   "-q", "-o", os.path.join(BASE, "cli", "assigned.exr")])
    R["cli_assign_result"] = [world_mod.current_image(bare.world).filepath != before,
                              bpy.path.abspath(world_mod.current_image(bare.world).filepath)
                              == os.path.join(BASE, "cli", "assigned.exr"),
                              round(math.degrees(world_mod.mapping_node(bare.world)
                                                 .inputs["Rotation"].default_value[2]), 4),
                              len(world_mod.find_groups())]

    mark('9b')
    # 9b. A camera moved up: the second height's sky from the first height's tables.
    req_mod = import_module(MOD + ".addon.request")
    cbake = import_module(MOD + ".core.pipeline.bake")
    hs = bpy.data.scenes.new("Heights")
    hs.skybake.model = "bruneton08"
    hs.skybake.width, hs.skybake.height = 64, 32
    R["heights"], skies = [], []
    for alt in (1000.0, 4000.0):
        hs.skybake.altitude = alt
        out = os.path.join(BASE, "heights", f"h{int(alt)}.exr")
        req = req_mod.build_request(hs, output_exr=out)
        res = cbake.bake(req)
        R["heights"].append([res.plan.cache.hit, res.plan.cache.key])
        skies.append(exr.read_exr(res.exr_path)[0][..., :3])
    R["heights_differ"] = bool(np.abs(skies[0] - skies[1]).max() > 1e-3 * skies[0].max())
    bpy.data.scenes.remove(hs)

    R["top_level_core_after"] = "core" in sys.modules or "skybake" in sys.modules
    R["blocked_loaded"] = sorted(n for n in sys.modules
                                 if n.split(".")[0] in blocked_imports.BLOCKED)
    R["exr_backend"] = import_module(MOD + ".core.images.exr_backends").choose()

    mark('10')
    # 10. Disable: nothing of Skybake runs; the skies and lamps stay in the
    #     file. Enabled again and disabled with the preference "Remove Skies
    #     When Disabled": nothing of Skybake is left, the user's world is as before.
    bpy.ops.preferences.addon_disable(module=MOD)
    R["disabled"] = MOD not in bpy.context.preferences.addons
    R["cli_unregistered"] = cli._handle is None
    R["kept_on_disable"] = {
        "node_groups": [g.name for g in bpy.data.node_groups],
        "images": sorted(i.get("skybake") for i in bpy.data.images if i.get("skybake")),
        "lamps": sorted(o.get("skybake") for o in bpy.data.objects
                        if o.type == "LIGHT" and o.get("skybake")),
        "worlds": sorted(w.name for w in bpy.data.worlds),
        "bare_shows_sky": bare.world is not None and world_mod.current_image(bare.world)
                          == bare_image,
        "surface_from": scene.world.node_tree.nodes["World Output"].inputs["Surface"]
                        .links[0].from_node.name,
        "scene_prop": hasattr(bpy.types.Scene, "skybake"),
        "operator_registered": hasattr(bpy.types, "SKYBAKE_OT_bake"),
        "handlers": ours_in_handlers(),
    }
    bpy.ops.preferences.addon_enable(module=MOD)
    bpy.context.preferences.addons[MOD].preferences.remove_on_disable = True
    bpy.ops.preferences.addon_disable(module=MOD)
    t = scene.world.node_tree
    R["after_disable"] = {
        "node_groups": [g.name for g in bpy.data.node_groups],
        "images": [i.name for i in bpy.data.images if i.get("skybake")],
        "lights": [l.name for l in bpy.data.lights],
        "light_objects": [o.name for o in bpy.data.objects if o.type == "LIGHT"],
        "actions": [a.name for a in bpy.data.actions],
        "worlds": sorted(w.name for w in bpy.data.worlds),
        "bare_world": bare.world.name if bare.world else None,
        "surface_from": t.nodes["World Output"].inputs["Surface"].links[0].from_node.name,
        "nodes": sorted(n.name for n in t.nodes),
        "user_value": t.nodes["User Value"].outputs[0].default_value,
        "scene_prop": hasattr(bpy.types.Scene, "skybake"),
        "operator_registered": hasattr(bpy.types, "SKYBAKE_OT_bake"),
    }
    R["handlers_after"] = ours_in_handlers()
    mark("end")
''')


# A render farm opens the saved file with no Skybake installed: the world's
# image sequence and the lamp's keyframes alone must give each frame its sky.
FARM = addon_scenario.FARM_PRELUDE + r'''
import numpy as np
import bpy
R = {}
bpy.ops.wm.open_mainfile(filepath=BLEND)
R["addons"] = [a for a in bpy.context.preferences.addons.keys() if "skybake" in a]
scene = bpy.data.scenes["Scene"]
st = scene.render.image_settings
st.file_format, st.color_mode, st.color_depth = "OPEN_EXR", "RGB", "32"
scene.render.use_file_extension = False
lamp = next(o for o in scene.objects if o.type == "LIGHT" and o.get("skybake") == "sun")
for f in (2, 4):
    scene.frame_set(f)
    path = os.path.join(BASE, f"farm{f}.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True, scene=scene.name)
    img = bpy.data.images.load(path, check_existing=False)
    px = np.array(img.pixels[:], dtype=np.float32).reshape(-1, 4)[:, :3]
    R[f"frame{f}"] = {"mean": px.mean(axis=0).tolist(), "energy": lamp.data.energy}
R["missing_images"] = [i.name for i in bpy.data.images
                       if i.source in ("FILE", "SEQUENCE") and not i.has_data and i.users
                       and not os.path.exists(bpy.path.abspath(i.filepath))]
with open(OUT, "w") as fh:
    json.dump(R, fh)
'''


@pytest.fixture(scope="module")
def scenario(tmp_path_factory, blender):
    base = tmp_path_factory.mktemp("skybake_blender")
    result = addon_scenario.run(base, SCENARIO, python=blender.python)
    blend = base / "farm.blend"
    if blend.exists():
        result["farm"] = addon_scenario.run_farm(blender.python, base / "farm", blend, FARM)
    return result


_get = addon_scenario.get


@pytest.mark.blender
def test_installs_and_enables_as_extension(scenario):
    assert _get(scenario, "enabled") is True
    # The repository's core must not be what the extension runs on.
    assert _get(scenario, "repo_core_importable") is False
    assert _get(scenario, "model_enum") == "preetham99"
    # Nothing in the extension imported a top-level `core` (it would not
    # exist in a real Blender).
    assert _get(scenario, "top_level_core_after") is False
    # The whole scenario ran without the packages Blender does not ship:
    # they could not be imported and none was; EXR files went through
    # Blender's OpenImageIO.
    assert _get(scenario, "blocked_importable") == []
    assert _get(scenario, "blocked_loaded") == []
    assert _get(scenario, "exr_backend") == "oiio"


@pytest.mark.blender
def test_coordinates_field_fills_lat_lon(scenario):
    lat, lon = _get(scenario, "coords")
    assert (lat, lon) == pytest.approx((48.8584, 2.2945), abs=1e-5)     # float32 properties
    assert _get(scenario, "coords_dms") == pytest.approx(
        (48 + 51 / 60 + 30 / 3600, 2 + 17 / 60 + 40 / 3600), abs=1e-5)


@pytest.mark.blender
def test_panels_in_world_properties_and_sidebar(scenario):
    assert _get(scenario, "panels") == [["PROPERTIES", "Skybake"], ["VIEW_3D", "Skybake"]]
    assert _get(scenario, "panel_tab") == ["Skybake"]
    assert _get(scenario, "panel_context") == ["world"]
    assert _get(scenario, "ui_problems") == []
    seen = _get(scenario, "ui_seen")
    assert seen["props"] > 40 and seen["ops"] >= 10      # both copies drew everything


@pytest.mark.blender
def test_readouts_match_published_sun_times(scenario):
    r = _get(scenario, "readout")
    # Paris, 2025-06-21, CEST: sunrise 05:47, sunset 21:58 (published
    # almanac times, standard -0.833 deg horizon).
    def minutes(hhmm):
        h, m = hhmm.split(":")
        return 60 * int(h) + int(m)
    assert abs(minutes(r["sunrise"]) - minutes("05:47")) <= 2
    assert abs(minutes(r["sunset"]) - minutes("21:58")) <= 2
    # 12:00 CEST = 10:00 UTC, against pvlib's independent SPA.
    pvlib = pytest.importorskip("pvlib")
    import pandas as pd
    p = pvlib.solarposition.get_solarposition(pd.DatetimeIndex([pd.Timestamp("2025-06-21 10:00Z")]),
                                              48.8584, 2.2945, altitude=0.0)
    assert r["elevation"] == pytest.approx(float(p["apparent_elevation"].iloc[0]), abs=0.02)
    assert r["azimuth"] == pytest.approx(float(p["azimuth"].iloc[0]), abs=0.02)


@pytest.mark.blender
def test_worker_jobs_return_cancel_and_report(scenario):
    assert _get(scenario, "job_ok") == [42, True, False, 0.5, "Test: half"]
    assert _get(scenario, "job_busy_refused") is True
    assert _get(scenario, "job_cancelled") == [True, True, None]
    assert "sun_elevation_deg = -30" in _get(scenario, "job_error")


@pytest.mark.blender
def test_bad_input_is_reported_not_raised(scenario):
    res = _get(scenario, "bad_date")
    assert len(res) == 1 and res[0].startswith("ERROR") and "day 31" in res[0], res
    assert _get(scenario, "bad_date_made_group") is False


@pytest.mark.blender
def test_bake_assigns_linear_image(scenario):
    assert _get(scenario, "bake_disc") == ["FINISHED"]
    assert _get(scenario, "image_colorspace") == _get(scenario, "working_space")
    assert _get(scenario, "lamp_angle") == pytest.approx(math.radians(0.545), rel=1e-3)


@pytest.mark.blender
def test_sun_lamp_matches_sun_in_texture(scenario):
    # Sun disc baked into the texture: the lamp carries no second sun...
    assert _get(scenario, "disc_lamp_energy") == 0.0
    # ...and points from where the texture's brightest texel is (within a
    # texel diagonal: the disc is smaller than a texel).
    assert _get(scenario, "disc_angle_tex_lamp") < 1.5 * _get(scenario, "texel_deg")


@pytest.mark.blender
def test_north_offset_turns_sky_and_lamp_together_in_a_render(scenario):
    assert _get(scenario, "mapping_rotation_z") == pytest.approx(math.radians(30.0), abs=1e-6)
    d0 = np.array(_get(scenario, "meta_sun_dir"))
    d30 = np.array(_get(scenario, "lamp_sun_dir_offset"))
    az0, az30 = (math.degrees(math.atan2(d[0], d[1])) for d in (d0, d30))
    assert (az30 - az0) % 360.0 == pytest.approx(30.0, abs=0.01)      # clockwise from above
    assert d30[2] == pytest.approx(d0[2], abs=1e-6)
    # The lamp turned by the offset: world azimuth = compass azimuth + 30 deg.
    # The panoramic Cycles render of the world shows the sun where the lamp
    # comes from (two texels of 2.8 deg: linear interpolation + pixel grid).
    assert _get(scenario, "pano_angle_render_lamp") < 2.0 * 180.0 / 64


@pytest.mark.blender
def test_noon_brighter_dusk_warmer(scenario):
    assert _get(scenario, "bake_noon") == ["FINISHED"]
    assert _get(scenario, "bake_dusk") == ["FINISHED"]
    noon, dusk = np.array(_get(scenario, "noon")), np.array(_get(scenario, "dusk"))
    assert noon.sum() > 2.0 * dusk.sum()
    assert dusk[0] / dusk[2] > noon[0] / noon[2]
    assert _get(scenario, "noon_energy") > _get(scenario, "dusk_energy") > 0.0
    nc, dc = _get(scenario, "noon_color"), _get(scenario, "dusk_color")
    assert dc[0] / dc[2] > nc[0] / nc[2]


@pytest.mark.blender
def test_rebake_does_not_duplicate_and_keeps_user_nodes(scenario):
    assert _get(scenario, "sync_sun") == ["FINISHED"]
    assert _get(scenario, "bake_again") == ["FINISHED"]
    c = _get(scenario, "census_after_bakes")
    assert c["group_nodes"] == 1 and c["node_groups"] == 1
    assert c["sun_objects"] == 1
    # The Moon was up at 13:48 (a Skybake Moon was made) and down at 21:12,
    # the last bake: the same one lamp, hidden, strength 0.
    assert c["moon_objects"] == [[True, 0.0]]
    assert c["light_objects"] == 2 and c["lights"] == 2
    assert c["skybake_images"] == 1
    assert c["surface_from"] == "Skybake Sky"
    assert c["user_nodes"] == ["User Background", "User Value"]
    assert c["user_value"] == 0.625
    assert c["user_bg_color"] == pytest.approx([0.2, 0.3, 0.4, 1.0])


@pytest.mark.blender
def test_timelapse_frames_differ_without_handlers(scenario):
    assert _get(scenario, "timelapse") == ["FINISHED"]
    assert _get(scenario, "seq_source") == "SEQUENCE"
    files = _get(scenario, "seq_files")
    assert len([f for f in files if f.endswith(".exr")]) == 3
    assert _get(scenario, "texture_image_is_sequence") is True
    f1, f3 = _get(scenario, "frames")["2"], _get(scenario, "frames")["4"]
    assert f1["energy"] > f3["energy"]                       # 18:30 vs 21:30 local
    assert f1["sun_dir"][2] > f3["sun_dir"][2]               # the sun goes down
    assert np.array(f1["mean"]).sum() > 1.5 * np.array(f3["mean"]).sum()
    # Frame 2 + k of the scene shows file k, and only file k.
    err = np.array(_get(scenario, "frame_file_error"))
    assert err.shape == (3, 3)
    assert np.all(np.diag(err) < 0.01), err
    assert np.all(np.argmin(err, axis=1) == [0, 1, 2]), err
    assert np.all(err[~np.eye(3, dtype=bool)] > 0.05), err   # the skies do differ
    assert _get(scenario, "lamp_action") is True
    c = _get(scenario, "census_after_timelapse")
    assert c["group_nodes"] == 1 and c["sun_objects"] == 1
    assert c["moon_objects"] == [[True, 0.0]]   # the Moon is down on every frame
    assert c["skybake_images"] == 1          # the static sky it replaced is gone
    # Nothing runs on frame changes or depsgraph updates (the sequence and the
    # keyframes play by themselves; see the farm test below).
    assert [h for h in _get(scenario, "handlers")
            if h.startswith(("frame_change", "depsgraph"))] == []


@pytest.mark.blender
def test_render_farm_without_skybake_renders_the_timelapse(scenario):
    farm = _get(scenario, "farm")
    assert "error" not in farm, farm.get("error")
    assert farm["addons"] == []
    f1, f3 = farm["frame2"], farm["frame4"]
    frames = _get(scenario, "frames")
    assert f1["energy"] == pytest.approx(frames["2"]["energy"], rel=1e-6)
    assert f3["energy"] == pytest.approx(frames["4"]["energy"], rel=1e-6)
    # Same renders as with the extension (same seed and samples), and no
    # missing texture on any frame (Blender renders those magenta).
    assert f1["mean"] == pytest.approx(frames["2"]["mean"], rel=1e-3, abs=1e-4)
    assert f3["mean"] == pytest.approx(frames["4"]["mean"], rel=1e-3, abs=1e-4)
    assert farm["missing_images"] == []


@pytest.mark.blender
def test_compare_writes_contact_sheet_and_restores_scene(scenario):
    assert _get(scenario, "compare") == ["FINISHED"]
    w, h = _get(scenario, "compare_sheet")
    # Two presets (rows) x one model (column) of 32 x 32 renders, with the
    # contact sheet's default 8 px padding, 18 px labels and title line.
    assert (w, h) == (8 + 32 + 8, 18 + 8 + 2 * (32 + 18 + 8))
    assert _get(scenario, "compare_restored") is True


@pytest.mark.blender
def test_compare_without_camera_uses_the_test_scene(scenario):
    assert _get(scenario, "nocam_compare") == ["FINISHED"]
    # One 320 x 180 render of the built-in test scene, then the sheet margins.
    assert _get(scenario, "nocam_sheet") == [8 + 320 + 8, 18 + 8 + 180 + 18 + 8]
    p = _get(scenario, "nocam_panel")
    assert p["std"] > 10.0                                     # a scene, not a flat colour
    assert p["top"][2] > p["top"][0]                           # blue sky above
    assert max(abs(a - b) for a, b in zip(p["top"], p["bottom"], strict=True)) > 20   # ground below
    # The test scene, its world and lamp are gone again; nothing else changed.
    assert _get(scenario, "nocam_unchanged") is True


@pytest.mark.blender
def test_a_second_camera_height_reuses_the_first_heights_tables(scenario):
    (hit1, key1), (hit2, key2) = _get(scenario, "heights")
    assert hit1 in ("computed", "disk") and hit2 == "memory"
    assert key1 == key2                         # one table set for every height above the ground
    assert _get(scenario, "heights_differ") is True


@pytest.mark.blender
def test_presets_and_cli(scenario):
    assert "Test_Place.py" in _get(scenario, "preset_files")
    assert _get(scenario, "preset_dir_in_base") is True
    assert _get(scenario, "preset_latitude") == pytest.approx(48.8584, abs=1e-3)
    assert _get(scenario, "cli_registered") is True
    assert _get(scenario, "cli_sun") == 0
    assert _get(scenario, "cli_bake") == 0 and _get(scenario, "cli_bake_file") is True
    assert _get(scenario, "cli_bad") == 2
    # `blender -c skybake assign`: bakes into the named scene, the north
    # offset goes to the world Mapping, no second node group appears.
    assert _get(scenario, "cli_assign") == 0
    assert _get(scenario, "cli_assign_result") == [True, True, 45.0, 1]


@pytest.mark.blender
def test_remove_operator_restores_the_users_world(scenario):
    assert _get(scenario, "remove") == ["FINISHED"]
    a = _get(scenario, "after_remove")
    assert a["surface_from"] == "User Background"
    assert a["group_node"] is False and a["lamp"] is False
    assert a["bare_still_has_sky"] is True and a["node_groups"] == 1   # the other scene's


@pytest.mark.blender
def test_disable_keeps_skies_or_leaves_nothing_behind(scenario):
    assert _get(scenario, "bake_bare") == ["FINISHED"]
    assert _get(scenario, "bare_world") == "Skybake World"
    b = _get(scenario, "bare")
    assert b["own_group"] and b["own_image"] and b["own_lamp"] and b["main_unchanged"]
    assert b["packed"] and b["in_tempdir"]
    # Baked in the working space the file had (4.5: always Linear Rec.709).
    assert b["colorspace"] == ("Linear Rec.2020" if _get(scenario, "has_working_space")
                               else "Linear Rec.709")
    assert _get(scenario, "user_preset_listed") is True
    assert b["preset_name"] == "user:my-haze" and b["baked_preset"].endswith("my-haze.toml")
    assert _get(scenario, "disabled") is True
    assert _get(scenario, "cli_unregistered") is True
    # By default the bare scene's sky and lamp stay; nothing of Skybake runs.
    k = _get(scenario, "kept_on_disable")
    assert len(k["node_groups"]) == 1 and "sky-image" in k["images"]     # the bare scene's
    assert "sun" in k["lamps"] and set(k["lamps"]) <= {"sun", "moon"}
    assert k["worlds"] == ["Skybake World", "World"] and k["bare_shows_sky"] is True
    assert k["surface_from"] == "User Background"          # Remove restored it before
    assert k["scene_prop"] is False and k["operator_registered"] is False
    assert k["handlers"] == []
    # With "Remove Skies When Disabled" nothing of Skybake is left.
    a = _get(scenario, "after_disable")
    assert a["node_groups"] == [] and a["images"] == []
    assert a["lights"] == [] and a["light_objects"] == [] and a["actions"] == []
    assert a["worlds"] == ["World"] and a["bare_world"] is None
    assert a["surface_from"] == "User Background"
    assert a["nodes"] == ["User Background", "User Value", "World Output"]
    assert a["user_value"] == 0.625
    assert a["scene_prop"] is False and a["operator_registered"] is False
    assert _get(scenario, "handlers_after") == []


# ---------------------------------------------------------------------------
# Live mode (scenario section 4b)
# ---------------------------------------------------------------------------

@pytest.mark.blender
def test_live_burst_of_edits_gives_one_full_bake_of_the_final_settings(scenario):
    assert _get(scenario, "live_default") is True
    assert _get(scenario, "live_timer_registered") is True     # an edit starts the timer
    assert _get(scenario, "live_pumped") is True               # ...which stops when done
    assert _get(scenario, "live_state") == "current"
    runs = _get(scenario, "live_runs")
    assert all(r["outcome"] == "ok" and r["applied"] for r in runs), runs
    full = [r for r in runs if r["kind"] == "full"]
    assert [(r["width"], r["height"]) for r in full] == [(128, 64)]    # one, at the set size
    previews = [r for r in runs if r["kind"] == "preview"]
    assert all((r["width"], r["height"]) == (32, 16) for r in previews)   # the preference
    # A preview first; more only if the burst outlasted max_wait (0.3 s).
    assert 1 <= len(previews) <= 1 + int(_get(scenario, "live_burst_s") / 0.3), runs
    assert runs[-1]["kind"] == "full"
    img = _get(scenario, "live_image")
    assert img["size"] == [128, 64] and img["images"] == 1
    assert img["record"]["preview"] is False
    # The world's image is the bake of the final settings, texel for texel,
    # in the file and in Blender's loaded pixels (float32 EXR).
    assert img["file_err"] <= 1e-6 * img["ref_max"]
    assert img["blender_err"] <= 1e-6 * img["ref_max"]
    assert img["lamp_energy"] == pytest.approx(img["ref_energy"], rel=1e-5)   # the Sun too
    assert _get(scenario, "live_final_time") == pytest.approx(15.1, abs=1e-5)
    assert _get(scenario, "live_readout")[-1].startswith("Last bake: full 128\u00d764 in ")
    # these settings with bruneton08 (earth seen from the ground), baked afresh in the
    # add-on: the tables come from the turbidity atlas that ships in the zip
    fresh = _get(scenario, "live_tables_fresh")
    assert fresh.get("hit") == "atlas", fresh


@pytest.mark.blender
def test_live_updates_the_node_tree_in_place(scenario):
    # Same node objects, links, group tree and image datablock before and
    # after the live bakes; the user's nodes untouched.
    assert _get(scenario, "live_tree_same") is True
    assert _get(scenario, "live_tree_same_end") is True


@pytest.mark.blender
def test_render_after_an_edit_uses_the_full_current_sky(scenario):
    assert _get(scenario, "live_preview_seen") is True
    assert _get(scenario, "live_preview_size") == [32, 16]
    r = _get(scenario, "render_after_preview")
    # The panoramic render shows the full-size sky of the new settings...
    assert r["state"] == "current" and r["size"] == [128, 64]
    assert r["err"] < 0.01, r
    assert r["err_old"] > 0.05, r                  # ...not the sky before the edit
    assert [(x["why"], x["kind"], x["outcome"]) for x in r["runs"]
            if x["why"] == "render"] == [("render", "full", "ok")]
    # The live bake the render superseded never replaced its sky.
    assert all(not x["applied"] for x in _get(scenario, "after_render_runs")
               if x["why"] == "live")
    assert _get(scenario, "after_render_state") == "current"
    assert _get(scenario, "stale_before_render") == "stale"
    assert _get(scenario, "render_after_edit") < 0.01
    # From a render thread: the main thread baked it (the timer woke it).
    t = _get(scenario, "render_thread")
    assert t["ended"] and t["woke_main"] and t["state"] == "current", t
    assert (t["last"]["why"], t["last"]["kind"], t["last"]["outcome"]) == ("render", "full", "ok")


@pytest.mark.blender
def test_animated_time_renders_each_frames_sky(scenario):
    anim = _get(scenario, "anim")
    assert anim["2"]["time"] == pytest.approx(13.0, abs=1e-4)     # linear 10:00 -> 16:00
    assert anim["3"]["time"] == pytest.approx(16.0, abs=1e-4)
    assert anim["2"]["err"] < 0.01 and anim["3"]["err"] < 0.01, anim
    runs = _get(scenario, "anim_runs")
    assert [(x["why"], x["outcome"]) for x in runs] == [("render", "ok")] * 2


@pytest.mark.blender
def test_save_with_live_on_bakes_a_stale_sky_first(scenario):
    assert _get(scenario, "save_state") == "current"
