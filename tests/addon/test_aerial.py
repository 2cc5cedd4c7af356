"""Aerial perspective in real Blender (4.5, 5.0, 5.3 through the ``blender``
fixture): emissive planes at 1, 10 and 50 km rendered with the switch on
match ``core.aerial.aerial`` for the same camera and sun within 3 %; the
switch off gives back the render and the compositor graph exactly as they
were (the artist's own node kept); an animated camera gets one volume per
frame; the saved files render the same in a fresh Blender with factory
settings and no Skybake (a farm).

Each plane's expected pixel is computed here from the geometry alone: the
pixel centre's ray of the pinhole camera, intersected with the plane, gives
the view direction and distance that ``aerial`` is asked about; the
rendered value must be ``T * emission + S`` of that answer. EEVEE needs an
OpenGL context: its half runs where a GPU device (``/dev/nvidia0``,
``/dev/dri``) or an EGL library (Mesa's software renderer on a machine with
no GPU: about 30 s more per Blender, shaders compiled on the CPU) exists, on
Windows and macOS, or with ``SKYBAKE_TEST_EEVEE=1``; ``SKYBAKE_TEST_EEVEE=0``
skips it.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from pathlib import Path

import addon_scenario
import numpy as np
import pytest
from aerial_geometry import CAMERA, EMISSION, PLANES, plane_centre

pytestmark = pytest.mark.blender


def _eevee_wanted() -> bool:
    flag = os.environ.get("SKYBAKE_TEST_EEVEE")
    if flag in ("0", "1"):
        return flag == "1"
    return sys.platform in ("win32", "darwin") or os.path.exists("/dev/nvidia0") \
        or os.path.exists("/dev/dri") or ctypes.util.find_library("EGL") is not None


SCENARIO = addon_scenario.script(r'''
    aerial_mod = import_module(MOD + ".addon.aerial")
    nodes_mod = import_module(MOD + ".addon.aerial_nodes")
    request_mod = import_module(MOD + ".addon.request")
    core_aerial = import_module(MOD + ".core.aerial")
    if os.environ.get("SKYBAKE_TEST_CACHE"):
        request_mod.cache_dir = lambda: os.environ["SKYBAKE_TEST_CACHE"]
    sys.path.insert(0, os.environ["SKYBAKE_AERIAL_GEOMETRY_DIR"])   # tests/addon
    import aerial_geometry as ta
    V5 = bpy.app.version >= (5, 0, 0)

    scene = bu.new_scene()
    bu.configure_cycles(scene, ta.W, ta.H, samples=1)
    s = scene.skybake
    s.latitude, s.longitude = 40.0, 0.0
    s.year, s.month, s.day, s.time = 2026, 6, 21, 10.0
    s.utc_offset, s.daylight_saving = 0.0, False
    s.sync_sun = s.sync_moon = False
    bu.world_background(scene.world).inputs["Color"].default_value = (0.1, 0.2, 0.3, 1.0)
    cam = bu.add_camera(scene, direction=(0, 1, 0), fov_rad=math.radians(ta.FOV_DEG),
                        location=ta.CAMERA)
    cam.data.clip_start, cam.data.clip_end = 0.1, 100000.0
    mat = bpy.data.materials.new("Glow")
    tree = bu.shader_tree(mat)
    tree.nodes.clear()
    em = tree.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*ta.EMISSION, 1.0)
    em.inputs["Strength"].default_value = 1.0
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(em.outputs[0], out.inputs["Surface"])
    for k, (dist, ang, el) in enumerate(ta.PLANES):
        c = ta.plane_centre(dist, ang, el)
        half = dist * math.tan(math.radians(ta.HALF_ANGLE_DEG))
        bpy.ops.mesh.primitive_plane_add(size=2.0 * half, location=tuple(c))
        ob = bpy.context.active_object
        ob.data.materials.append(mat)
        bu.aim(ob, tuple(np.array(ta.CAMERA) - c))     # its normal (+Z) faces the camera

    # The artist's own compositor: Render Layers -> Exposure (0) -> output.
    if V5:
        ctree = bpy.data.node_groups.new("Artist Comp", "CompositorNodeTree")
        ctree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
        rl = ctree.nodes.new("CompositorNodeRLayers")
        outn = ctree.nodes.new("NodeGroupOutput")
        scene.compositing_node_group = ctree
    else:
        scene.use_nodes = True
        ctree = scene.node_tree
        ctree.nodes.clear()
        rl = ctree.nodes.new("CompositorNodeRLayers")
        outn = ctree.nodes.new("CompositorNodeComposite")
    expo = ctree.nodes.new("CompositorNodeExposure")
    expo.name = "Artist Exposure"
    ctree.links.new(rl.outputs["Image"], expo.inputs["Image"])
    ctree.links.new(expo.outputs[0], outn.inputs[0])

    def graph():
        t = nodes_mod.scene_tree(scene)
        return {"nodes": sorted((n.name, n.bl_idname) for n in t.nodes),
                "links": sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name,
                                 l.to_socket.identifier) for l in t.links),
                "passes": [scene.view_layers[0].use_pass_position,
                           scene.view_layers[0].use_pass_z],
                "groups": sorted(g.name for g in bpy.data.node_groups),
                "images": sorted(i.name for i in bpy.data.images if i.type == "IMAGE")}

    def render(name, frame=None):
        if frame is not None:
            scene.frame_set(frame)
        st = scene.render.image_settings
        st.file_format, st.color_mode, st.color_depth = "OPEN_EXR", "RGB", "32"
        scene.render.use_file_extension = False
        path = os.path.join(BASE, name + ".exr")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scene.name)
        return exr.read_exr(path)[0][..., :3]

    def expect(frame_camera, label):
        """aerial() for each plane's pixel ray, from the geometry alone."""
        req = request_mod.build_request(scene)
        rows = []
        for dist, ang, el in ta.PLANES:
            hit = ta.plane_pixel(dist, ang, el, camera=frame_camera)
            if hit is None:
                continue
            (i, j), p = hit
            v = p - np.array(frame_camera)
            d = float(np.linalg.norm(v))
            res = core_aerial.aerial(req, (v / d)[None, :], np.array([d]),
                                     altitude_m=frame_camera[2])
            t_rgb, s_rgb = res.transmittance_rgb[0, 0], res.inscatter_rgb[0, 0]
            rows.append({"pixel": [i, j], "distance_m": d,
                         "expected": (t_rgb * np.array(ta.EMISSION) + s_rgb).tolist(),
                         "T": t_rgb.tolist(), "S": s_rgb.tolist()})
        return rows

    def draw_panel():
        """The panel's draw code against a recording stand-in for UILayout:
        every function, parameter and property it names must exist."""
        rna, seen = bpy.types.UILayout.bl_rna, {"problems": [], "labels": []}

        class Layout:
            def __getattr__(self, name):
                fn = rna.functions.get(name)
                if fn is None:
                    seen["problems"].append(f"no UILayout.{name}")
                params = {p.identifier for p in fn.parameters} if fn else set()

                def call(*a, **kw):
                    if set(kw) - params:
                        seen["problems"].append(f"{name}: {sorted(set(kw) - params)}")
                    if name == "label":
                        seen["labels"].append(kw.get("text", ""))
                    if name == "prop" and a[1] not in a[0].bl_rna.properties:
                        seen["problems"].append(f"no property {a[1]!r}")
                    return self
                return call

            def __setattr__(self, name, value):
                if name not in rna.properties:
                    seen["problems"].append(f"no UILayout property {name!r}")

        class Panel:
            layout = Layout()
        aerial_mod.draw_panel(Panel(), bpy.context)
        return seen

    R["version"] = list(bpy.app.version)
    R["panel_off"] = draw_panel()
    R["graph_before"] = graph()
    engines = ["CYCLES"] + (["EEVEE"] if os.environ.get("SKYBAKE_TEST_EEVEE_RUN") == "1" else [])
    mark("setup")
    for engine in engines:
        if engine == "EEVEE":
            scene.render.engine = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) \
                else "BLENDER_EEVEE"
            scene.eevee.taa_render_samples = 1
        key = engine.lower()
        scene.frame_set(1)
        off0 = render(key + "_never")
        np.save(os.path.join(BASE, key + "_never.npy"), off0)
        scene.skybake_aerial.enabled = True
        mark(key + " baked")
        R[key + "_status"] = scene.skybake_aerial.status
        R[key + "_graph_on"] = graph()
        R[key + "_info"] = aerial_mod.info(scene)
        R[key + "_panel"] = draw_panel()
        on = render(key + "_on")
        np.save(os.path.join(BASE, key + "_on.npy"), on)
        R[key + "_expect"] = expect(ta.CAMERA, "still")
        R[key + "_got"] = [on[r["pixel"][0], r["pixel"][1]].tolist() for r in R[key + "_expect"]]
        scene.skybake_aerial.enabled = False
        R[key + "_graph_off"] = graph()
        np.save(os.path.join(BASE, key + "_off.npy"), render(key + "_off"))
        mark(key + " done")

    # A scene with no compositor: Skybake makes one and takes it away again.
    bare = bpy.data.scenes.new("Bare")
    bare.world = scene.world
    bare.camera = cam
    bare.skybake.latitude = 40.0
    bare_before = {"tree": nodes_mod.scene_tree(bare) is not None,
                   "use_compositing": bare.render.use_compositing,
                   "groups": sorted(g.name for g in bpy.data.node_groups)}
    bare.skybake_aerial.enabled = True
    t_on = nodes_mod.scene_tree(bare)
    R["bare_on"] = {"tree": t_on is not None, "group_nodes": len(nodes_mod.find_nodes(t_on)),
                    "status": bare.skybake_aerial.status}
    bare.skybake_aerial.enabled = False
    R["bare"] = {"before": bare_before,
                 "after": {"tree": nodes_mod.scene_tree(bare) is not None,
                           "use_compositing": bare.render.use_compositing,
                           "groups": sorted(g.name for g in bpy.data.node_groups)}}
    bpy.data.scenes.remove(bare)

    # A still file, saved with the volume packed.
    scene.render.engine = "CYCLES"
    proj = os.path.join(BASE, "proj")
    os.makedirs(proj)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(proj, "still.blend"))
    scene.skybake_aerial.enabled = True
    np.save(os.path.join(BASE, "still_on.npy"), render("still_on"))
    R["still_packed"] = [i.packed_file is not None for i in bpy.data.images
                         if i.get("skybake", "").startswith("aerial")]
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(proj, "still.blend"))
    scene.skybake_aerial.enabled = False

    # An animated camera: up from 2 m (frame 1) to HIGH_Z (frame 5), 251 m at
    # frame 3 (the ease in and out is symmetric).
    scene.frame_start, scene.frame_end = 1, 5
    for f, z in ((1, ta.CAMERA[2]), (5, ta.HIGH_Z)):
        cam.location = (0.0, 0.0, z)
        cam.keyframe_insert("location", frame=f)
    scene.skybake_aerial.animated = True
    scene.skybake_aerial.enabled = True
    mark("animated baked")
    R["anim_status"] = scene.skybake_aerial.status
    imgs = {i.get("skybake"): i for i in bpy.data.images
            if i.get("skybake", "").startswith("aerial")}
    folder = aerial_mod.info(scene)["folder"]
    first = os.path.basename(bpy.path.abspath(imgs["aerial-inscatter"].filepath))
    stem = first[:-len("_S_0000.exr")]
    files = sorted(n for n in os.listdir(folder) if n.startswith(stem + "_S_"))
    R["anim_files"] = files
    per = [exr.read_exr(os.path.join(folder, n))[0][..., :3] for n in files]
    R["anim_frame_diff"] = [float(np.max(np.abs(per[k] - per[0]) / (np.abs(per[0]) + 1e-6)))
                            for k in range(len(per))]
    # Frame 3 (251 m) lies between volumes baked at anchor heights 168 and 334 m.
    mid = (0.0, 0.0, 0.5 * (ta.CAMERA[2] + ta.HIGH_Z))
    R["mid_z"] = (scene.frame_set(3), tuple(cam.matrix_world.translation))[1][2]
    middle = render("anim_mid", frame=3)
    R["mid_expect"] = expect(mid, "middle")
    R["mid_got"] = [middle[r["pixel"][0], r["pixel"][1]].tolist() for r in R["mid_expect"]]
    top = (0.0, 0.0, ta.HIGH_Z)
    last = render("anim_last", frame=5)
    np.save(os.path.join(BASE, "anim_last.npy"), last)
    R["anim_expect"] = expect(top, "top")
    R["anim_got"] = [last[r["pixel"][0], r["pixel"][1]].tolist() for r in R["anim_expect"]]
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(proj, "anim.blend"))
    mark("end")
''')


FARM = addon_scenario.FARM_PRELUDE + r'''
import numpy as np
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.open_mainfile(filepath=BLEND, load_ui=False)
R = {"addons": [a for a in bpy.context.preferences.addons.keys() if "skybake" in a]}
scene = bpy.data.scenes["Scene"]
scene.frame_set(int(os.environ.get("FARM_FRAME", "1")))
st = scene.render.image_settings
st.file_format, st.color_mode, st.color_depth = "OPEN_EXR", "RGB", "32"
scene.render.use_file_extension = False
path = os.path.join(BASE, "farm.exr")
scene.render.filepath = path
bpy.ops.render.render(write_still=True, scene=scene.name)
img = bpy.data.images.load(path, check_existing=False)
px = np.array(img.pixels[:], np.float32).reshape(img.size[1], img.size[0], 4)[::-1, :, :3]
np.save(os.path.join(BASE, "farm.npy"), px)
with open(OUT, "w") as fh:
    json.dump(R, fh)
'''


@pytest.fixture(scope="module")
def scenario(tmp_path_factory, blender):
    base = tmp_path_factory.mktemp("skybake_aerial")
    cache = tmp_path_factory.getbasetemp() / "aerial_cache"
    cache.mkdir(exist_ok=True)
    os.environ["SKYBAKE_TEST_CACHE"] = str(cache)
    os.environ["SKYBAKE_TEST_EEVEE_RUN"] = "1" if _eevee_wanted() else "0"
    os.environ["SKYBAKE_AERIAL_GEOMETRY_DIR"] = str(Path(__file__).resolve().parent)
    r = addon_scenario.run(base, SCENARIO, python=blender.python, timeout_s=900)
    r["base"] = base
    r["python"] = blender.python
    return r


def _close(got, expected, rel):
    got, expected = np.asarray(got), np.asarray(expected)
    return float(np.max(np.abs(got - expected) / np.abs(expected))) <= rel


@pytest.mark.parametrize("engine", ["cycles", "eevee"])
def test_planes_match_core_aerial(scenario, engine):
    if engine == "eevee" and not _eevee_wanted():
        pytest.skip("EEVEE needs an OpenGL context (none here: no GPU device, no EGL library)")
    rows = addon_scenario.get(scenario, f"{engine}_expect")
    got = scenario[f"{engine}_got"]
    assert scenario[f"{engine}_status"] == "", scenario[f"{engine}_status"]
    for row, px in zip(rows, got, strict=True):
        # The atmosphere changes the plane's colour by more than the tolerance.
        assert not _close(px, np.array(EMISSION), 0.05), (row, px)
        assert _close(px, row["expected"], 0.03), (row, px)
    # Farther planes lose more of their own light.
    assert rows[0]["T"][1] > rows[1]["T"][1] > rows[2]["T"][1]


@pytest.mark.parametrize("engine", ["cycles", "eevee"])
def test_switch_off_restores_render_and_graph(scenario, engine):
    if engine == "eevee" and not _eevee_wanted():
        pytest.skip("EEVEE needs an OpenGL context (none here: no GPU device, no EGL library)")
    on_graph = addon_scenario.get(scenario, f"{engine}_graph_on")
    base = scenario["base"]
    never = np.load(base / f"{engine}_never.npy")
    off = np.load(base / f"{engine}_off.npy")
    on = np.load(base / f"{engine}_on.npy")
    np.testing.assert_allclose(off, never, rtol=1e-6, atol=1e-7)
    assert float(np.max(np.abs(on - never))) > 1e-2          # it was on in between
    before = scenario["graph_before"]
    assert scenario[f"{engine}_graph_off"] == before
    # On: the artist's Exposure node is still there, now fed by Skybake's node.
    assert ("Artist Exposure", "CompositorNodeExposure") in map(tuple, on_graph["nodes"])
    feeds = [tuple(lk) for lk in on_graph["links"] if lk[2] == "Artist Exposure"]
    assert len(feeds) == 1 and feeds[0][0] == "Skybake Aerial", feeds
    # The background (sky) pixels are untouched: row 0 is above every plane.
    np.testing.assert_allclose(on[0], never[0], rtol=1e-5, atol=1e-6)


def test_volume_range_from_clip_and_extent(scenario):
    lay = addon_scenario.get(scenario, "cycles_info")["layout"]
    far_point = max(np.linalg.norm(plane_centre(*p) - np.array(CAMERA)) for p in PLANES)
    # Clip start 0.1 m -> the 1 m floor; far: the farthest plane's corner, < clip end.
    assert lay["near_m"] == pytest.approx(1.0)
    assert far_point < lay["far_m"] < 1.1 * far_point


def test_animated_camera_gets_a_volume_per_frame(scenario):
    files = addon_scenario.get(scenario, "anim_files")
    assert scenario["anim_status"] == ""
    assert len(files) == 5, files
    diff = scenario["anim_frame_diff"]
    assert scenario["mid_z"] == pytest.approx(251.0, abs=1e-3)
    assert len(scenario["anim_expect"]) >= 2       # planes seen from the top camera
    assert diff[0] == 0.0 and diff[1] > 0.01
    assert all(b > a for a, b in zip(diff[1:], diff[2:], strict=False))  # farther
    for key in ("anim", "mid"):
        assert len(scenario[f"{key}_expect"]) >= 2
        for row, px in zip(scenario[f"{key}_expect"], scenario[f"{key}_got"], strict=True):
            assert _close(px, row["expected"], 0.03), (key, row, px)


@pytest.mark.parametrize("name,frame,ref", [("still", 1, "still_on"), ("anim", 5, "anim_last")])
def test_saved_file_renders_the_same_on_a_farm(scenario, tmp_path, name, frame, ref):
    addon_scenario.get(scenario, "anim_got")
    blend = Path(scenario["base"]) / "proj" / f"{name}.blend"
    os.environ["FARM_FRAME"] = str(frame)
    r = addon_scenario.run_farm(scenario["python"], tmp_path / "farm", blend, FARM)
    assert "error" not in r, r.get("error")
    assert r["addons"] == []
    px = np.load(tmp_path / "farm" / "farm.npy")
    want = np.load(Path(scenario["base"]) / f"{ref}.npy")
    np.testing.assert_allclose(px, want, rtol=1e-4, atol=1e-5)


def test_a_compositor_skybake_made_goes_again(scenario):
    on = addon_scenario.get(scenario, "bare_on")
    assert on == {"tree": True, "group_nodes": 1, "status": ""}
    bare = scenario["bare"]
    assert bare["before"]["tree"] is False
    assert bare["after"] == bare["before"]


def test_panel_draws_and_states_the_range(scenario):
    off = addon_scenario.get(scenario, "panel_off")
    on = scenario["cycles_panel"]
    assert off["problems"] == [] and on["problems"] == []
    assert any("nothing is computed" in s for s in off["labels"])
    lay = scenario["cycles_info"]["layout"]
    assert any(f"{lay['far_m'] / 1000:.3g} km" in s and "1 m" in s for s in on["labels"]), on
