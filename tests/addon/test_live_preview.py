"""Live mode's approximate preview in real Blender (4.5, 5.0, 5.3; the
extension installed from its zip, tests/helpers/addon_scenario.py).

A live edit whose exact tables would be computed first -- a camera 1 km up,
at a turbidity baked nowhere else, with an empty cache folder -- shows the
fast stand-in's preview (``core.pipeline.preview``), marked approximate on
the image and in the panel; the exact full-size sky follows and replaces it.
"""
from __future__ import annotations

import addon_scenario
import pytest

SCENARIO = addon_scenario.script(r'''
    live_bake = import_module(MOD + ".addon.live_bake")
    live_mod = import_module(MOD + ".addon.live")
    sky_mod = import_module(MOD + ".addon.sky")
    world_mod = import_module(MOD + ".addon.world")
    req_mod = import_module(MOD + ".addon.request")
    core_bake = import_module(MOD + ".core.pipeline.bake")
    exr = import_module(MOD + ".core.images.exr")
    req_mod.cache_dir = lambda: os.path.join(BASE, "cache")      # an empty cache folder
    bpy.context.preferences.addons[MOD].preferences.live_preview_width = 32
    scene = bu.new_scene()
    s = scene.skybake
    s.model = "bruneton08"
    s.width, s.height = 128, 64
    R["first"] = live_bake.bake_now(scene, "test")      # live follows a Skybake sky

    def pump(until, limit):
        t0 = _time_mod.time()
        while _time_mod.time() - t0 < limit:
            delay = live_bake.tick()
            if until():
                return True
            _time_mod.sleep(min(delay or 0.02, 0.02))
        return False

    def shown_approx():
        sh = sky_mod.shown(scene.world)
        return sh is not None and sh.approximate
    n0 = len(live_bake.history)
    s.use_turbidity = True
    s.turbidity = 2.2
    s.altitude = 1000.0
    R["seen"] = pump(shown_approx, 60.0)
    R["state"] = sky_mod.state(scene)
    R["readout"] = [t for _, t in live_mod.readout(live_bake.status(scene), True)]
    R["exact"] = pump(lambda: sky_mod.state(scene) == "current", 120.0)
    R["runs"] = list(live_bake.history)[n0:]
    img = world_mod.current_image(scene.world)
    R["record"] = img["skybake_baked"].to_dict()
    ref = core_bake.bake(req_mod.build_request(scene, output_exr=None))
    tex = exr.read_exr(bpy.path.abspath(img.filepath))[0][..., :3]
    R["final"] = {"hit": str(ref.plan.cache.hit),
                  "err": float(np.abs(tex - ref.image[..., :3]).mean() / ref.image[..., :3].mean())}
''')


@pytest.fixture(scope="module")
def scenario(blender, tmp_path_factory):
    return addon_scenario.run(tmp_path_factory.mktemp("live_preview"), SCENARIO,
                              python=blender.python)


@pytest.mark.blender
def test_live_preview_of_uncomputed_tables_is_an_approximate_stand_in(scenario):
    assert addon_scenario.get(scenario, "first") is None        # a first sky, at the ground
    assert scenario["seen"] is True
    assert scenario["state"] == "preview"
    assert any("Approximate preview" in t and "Hillaire 2020" in t
               for t in scenario["readout"]), scenario["readout"]
    assert scenario["exact"] is True
    runs = [(r["kind"], r["outcome"], r["approximate"]) for r in scenario["runs"]]
    assert ("preview", "ok", True) in runs and runs[-1] == ("full", "ok", False), runs
    assert scenario["record"]["approximate"] is False and scenario["record"]["preview"] is False
    # the exact sky is shown: what a bake of these settings gives now, from memory
    assert scenario["final"]["hit"] == "memory"
    assert scenario["final"]["err"] < 1e-3, scenario["final"]
