"""The compositor side of aerial perspective: one Skybake node group that
applies ``out = T * rendered + S`` per pixel, and its insertion into (and
removal from) the scene's compositor graph.

The group reads the Render Layers' Image, Alpha, Position (world position,
Blender units) and Depth passes and the camera's world location (three
inputs fed by plain drivers on the camera's transform: no Python runs at
render time, so ``--factory-startup`` renders the same). From the camera
to the pixel's point it forms the view direction and the distance, turns
them into the volume's (u, v, slice) coordinates (:mod:`.aerial_layout`)
and reads the ln T and in-scatter S images by four nearest-texel Map UV
lookups per distance slice, blended bilinearly in direction and linearly
in distance between the two neighbouring slices (ln T: exact where the air
between two slices is uniform; S: within 1 % where linear interpolation in
the slice index is off by 1.5 %) -- the same arithmetic on
Blender 4.5 (whose Map UV has no bilinear filter) and 5.x. Below the
volume's near distance T fades to 1 and S to 0 linearly; beyond its far
distance the last slice is used. Background pixels (Depth at or beyond the
camera's clip end, or Position zero: the sky texture, which already holds
the atmosphere) and pixels without passes (Position zero too: Cycles in the
viewport compositor, which gives passes to EEVEE only) pass unchanged. S is
weighted by the pixel's alpha, so a transparent film's edges stay
premultiplied.

The artist's compositor nodes are never deleted: the group node is added
beside them, each link from a Render Layers' Image output is rerouted
through it, and the links it replaced are remembered on the group node
(``skybake_links``); :func:`remove` puts them back, removes only the
nodes Skybake tagged, and restores the passes and compositor settings it
changed (remembered in the scene's ``skybake_aerial_restore``).
"""

from __future__ import annotations

import json
import math

import bpy

from . import compat
from .aerial_layout import Layout

TAG = "skybake"
ROLE_GROUP = "aerial-group"
ROLE_NODE = "aerial-node"
ROLE_TREE = "aerial-tree"            # a compositor tree Skybake created (5.0+)
ROLE_IMAGE_T = "aerial-transmittance"
ROLE_IMAGE_S = "aerial-inscatter"
GROUP_NAME = "Skybake Aerial Perspective"
LINKS_KEY = "skybake_links"
RESTORE_KEY = "skybake_aerial_restore"
CAMERA_INPUTS = ("Camera X", "Camera Y", "Camera Z")

_V5 = compat.VERSION >= (5, 0, 0)
_MATH = "ShaderNodeMath" if _V5 else "CompositorNodeMath"
_SEP = "ShaderNodeSeparateXYZ" if _V5 else "CompositorNodeSeparateXYZ"
_COMB = "ShaderNodeCombineXYZ" if _V5 else "CompositorNodeCombineXYZ"
_MIX = "ShaderNodeMix" if _V5 else "CompositorNodeMixRGB"
#: Blender 5.x: bilinear Map UV on tiles with one wrapped column each side;
#: 4.5 (Map UV: nearest or anisotropic only): four nearest texels blended here.
PAD = 1 if _V5 else 0


# ---------------------------------------------------------------------------
# Version differences of the compositor (4.5: scene.node_tree; 5.0+: a node
# group in scene.compositing_node_group)
# ---------------------------------------------------------------------------

def scene_tree(scene: bpy.types.Scene) -> bpy.types.NodeTree | None:
    """The compositor tree the scene renders with, or None (compositing off)."""
    if _V5:
        return scene.compositing_node_group
    return scene.node_tree if scene.use_nodes else None


def _ensure_scene_tree(scene: bpy.types.Scene, restore: dict) -> bpy.types.NodeTree:
    """The scene's compositor tree; one with Render Layers -> output is made
    (and remembered in ``restore``) where the scene has none."""
    if _V5:
        tree = scene.compositing_node_group
        if tree is None:
            tree = bpy.data.node_groups.new("Skybake Compositing", "CompositorNodeTree")
            tree[TAG] = ROLE_TREE
            tree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
            rl = tree.nodes.new("CompositorNodeRLayers")
            rl.scene = scene            # a new node shows the active scene
            rl.location = (-300.0, 0.0)
            out = tree.nodes.new("NodeGroupOutput")
            out.location = (300.0, 0.0)
            tree.links.new(rl.outputs["Image"], out.inputs[0])
            scene.compositing_node_group = tree
            restore["created_tree"] = True
        return tree
    if not scene.use_nodes:
        restore["use_nodes"] = False
        fresh = scene.node_tree is None
        scene.use_nodes = True          # 4.5 makes Render Layers -> Composite if new
        for node in scene.node_tree.nodes if fresh else ():
            if node.bl_idname == "CompositorNodeRLayers":
                node.scene = scene      # the default node shows the active scene
    return scene.node_tree


# ---------------------------------------------------------------------------
# Building the group
# ---------------------------------------------------------------------------

class _Graph:
    """Small helpers that add one node each and return its output socket."""

    def __init__(self, tree: bpy.types.NodeTree):
        self.tree = tree
        self.x = 0.0

    def _place(self, node):
        node.location = (self.x, 0.0)
        self.x += 20.0
        return node

    def _feed(self, socket, value) -> None:
        if isinstance(value, (int, float)):
            socket.default_value = float(value)
        else:
            self.tree.links.new(value, socket)

    def math(self, op: str, a, b=None, c=None, clamp: bool = False):
        node = self._place(self.tree.nodes.new(_MATH))
        node.operation = op
        node.use_clamp = clamp
        for i, value in enumerate((a, b, c)):
            if value is not None:
                self._feed(node.inputs[i], value)
        return node.outputs[0]

    def separate(self, vector):
        node = self._place(self.tree.nodes.new(_SEP))
        self.tree.links.new(vector, node.inputs[0])
        return node.outputs[0], node.outputs[1], node.outputs[2]

    def combine(self, x, y):
        node = self._place(self.tree.nodes.new(_COMB))
        self._feed(node.inputs[0], x)
        self._feed(node.inputs[1], y)
        node.inputs[2].default_value = 1.0     # Map UV multiplies by it (a UV pass's mask)
        return node.outputs[0]

    def mix(self, fac, a, b, blend: str = 'MIX'):
        """Colour mix: MIX lerps a -> b by fac; MULTIPLY/ADD with fac 1."""
        node = self._place(self.tree.nodes.new(_MIX))
        if _V5:
            node.data_type = 'RGBA'
            node.clamp_factor = True
            ins = (node.inputs[0], node.inputs[6], node.inputs[7])
            out = node.outputs[2]
        else:
            ins = (node.inputs[0], node.inputs[1], node.inputs[2])
            out = node.outputs[0]
        node.blend_type = blend
        self._feed(ins[0], fac)
        for sock, value in zip(ins[1:], (a, b), strict=True):
            if isinstance(value, tuple):
                sock.default_value = value
            else:
                self.tree.links.new(value, sock)
        return out

    def lookup(self, image_out, uv, bilinear: bool = False):
        node = self._place(self.tree.nodes.new("CompositorNodeMapUV"))
        if _V5:
            node.inputs["Interpolation"].default_value = 'Bilinear' if bilinear else 'Nearest'
            node.inputs["Extension X"].default_value = 'Extend'
            node.inputs["Extension Y"].default_value = 'Extend'
        else:
            node.filter_type = 'NEAREST'
        self.tree.links.new(image_out, node.inputs[0])
        self.tree.links.new(uv, node.inputs[1])
        return node.outputs[0]


def build_group(ng: bpy.types.NodeTree, layout: Layout, images: tuple, *,
                metres_per_unit: float, north_offset_deg: float, background_depth: float) -> None:
    """(Re)build the group's nodes for ``layout`` and the (T, S) ``images``."""
    iface = ng.interface
    if not any(s.item_type == 'SOCKET' for s in iface.items_tree):
        for name, kind in (("Image", "NodeSocketColor"), ("Alpha", "NodeSocketFloat"),
                           ("Position", "NodeSocketVector"), ("Depth", "NodeSocketFloat")):
            iface.new_socket(name, in_out='INPUT', socket_type=kind)
        for name in CAMERA_INPUTS:
            iface.new_socket(name, in_out='INPUT', socket_type='NodeSocketFloat')
        iface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
    ng.nodes.clear()
    g = _Graph(ng)
    gin = ng.nodes.new("NodeGroupInput")
    gout = ng.nodes.new("NodeGroupOutput")
    gout.location = (2000.0, 0.0)
    n_s = layout.slices

    if _V5:     # vector nodes: fewer full-frame passes
        cam = ng.nodes.new("ShaderNodeCombineXYZ")
        for i, c in enumerate(CAMERA_INPUTS):
            ng.links.new(gin.outputs[c], cam.inputs[i])
        rel = ng.nodes.new("ShaderNodeVectorMath")
        rel.operation = 'SUBTRACT'
        ng.links.new(gin.outputs["Position"], rel.inputs[0])
        ng.links.new(cam.outputs[0], rel.inputs[1])
        scaled = ng.nodes.new("ShaderNodeVectorMath")
        scaled.operation = 'SCALE'
        ng.links.new(rel.outputs[0], scaled.inputs[0])
        scaled.inputs["Scale"].default_value = metres_per_unit
        length = ng.nodes.new("ShaderNodeVectorMath")
        length.operation = 'LENGTH'
        ng.links.new(scaled.outputs[0], length.inputs[0])
        d = length.outputs["Value"]
        dx, dy, dz = g.separate(scaled.outputs[0])
        at = ng.nodes.new("ShaderNodeVectorMath")
        at.operation = 'LENGTH'
        ng.links.new(gin.outputs["Position"], at.inputs[0])
        surface = g.math('GREATER_THAN', at.outputs["Value"], 0.0)
    else:
        px, py, pz = g.separate(gin.outputs["Position"])
        dx, dy, dz = (g.math('MULTIPLY', g.math('SUBTRACT', p, gin.outputs[c]), metres_per_unit)
                      for p, c in zip((px, py, pz), CAMERA_INPUTS, strict=True))
        d = g.math('SQRT', g.math('ADD', g.math('MULTIPLY', dx, dx),
                                  g.math('ADD', g.math('MULTIPLY', dy, dy),
                                         g.math('MULTIPLY', dz, dz))))
        surface = g.math('GREATER_THAN', g.math('MAXIMUM', g.math('ABSOLUTE', px), g.math(
            'MAXIMUM', g.math('ABSOLUTE', py), g.math('ABSOLUTE', pz))), 0.0)
    # Direction -> (u, v) of the volume (aerial_layout.direction_uv).
    # Blender's DIVIDE gives 0 for d = 0 and ARCSINE clamps its argument to [-1, 1].
    e = g.math('ARCSINE', g.math('DIVIDE', dz, d))
    v = g.math('MULTIPLY_ADD', g.math('MULTIPLY', g.math('SIGN', e),
                                      g.math('SQRT', g.math('MULTIPLY', g.math('ABSOLUTE', e),
                                                            2.0 / math.pi))), 0.5, 0.5)
    phi = g.math('ARCTAN2', dy, dx)
    u = g.math('MULTIPLY_ADD', phi, -1.0 / (2.0 * math.pi),
               0.5 - north_offset_deg / 360.0)
    if north_offset_deg != 0.0:         # else u is in [0, 1] already
        u = g.math('WRAP', u, 1.0, 0.0)
    # Distance -> slice s0 (the one at or below d) and f between s0 and s0 + 1,
    # linear in distance: f = (d / d_s0 - 1) / (r - 1), r = d_k+1 / d_k.
    near, far = layout.near_m, layout.far_m
    r = (far / near) ** (1.0 / max(n_s - 1, 1))
    x = g.math('DIVIDE', g.math('MAXIMUM', d, near), near)          # d / near >= 1
    s0 = g.math('MINIMUM', g.math('FLOOR', g.math('LOGARITHM', x, r)), max(n_s - 2.0, 0.0))
    fs = g.math('MULTIPLY_ADD', g.math('DIVIDE', x, g.math('POWER', r, s0)), 1.0 / (r - 1.0),
                -1.0 / (r - 1.0), clamp=True)                       # 1 beyond far
    t_node, s_node = (ng.nodes.new("CompositorNodeImage") for _ in range(2))
    for node, image, name in ((t_node, images[0], "Transmittance"),
                              (s_node, images[1], "In-scatter")):
        node.name = node.label = f"Skybake {name}"
        node.image = image
    if layout.pad:
        sample = _bilinear_sampler(g, layout, u, v, s0, fs)
    else:
        sample = _nearest_sampler(g, layout, u, v, s0, fs)
    _compose(g, gin, gout, sample(t_node), sample(s_node), d, near, background_depth, surface)
    ng["skybake_layout"] = json.dumps(layout.to_dict())


def _bilinear_sampler(g: _Graph, layout: Layout, u, v, s0, fs):
    """Blender 5.x: two bilinear Map UV lookups (slices s0, s0 + 1) per image."""
    n_s, w, wt = layout.slices, layout.width, layout.width + 2 * layout.pad
    # Tile k starts at column k * wt; texel j's centre is at pad + j + 1/2.
    a = g.math('MULTIPLY_ADD', u, w / (n_s * wt), layout.pad / (n_s * wt))
    u0 = g.math('MULTIPLY_ADD', s0, 1.0 / n_s, a)
    u1 = g.math('ADD', u0, 1.0 / n_s)
    uv0, uv1 = g.combine(u0, v), g.combine(u1, v)

    def sample(image_node):
        return g.mix(fs, g.lookup(image_node.outputs[0], uv0, bilinear=True),
                     g.lookup(image_node.outputs[0], uv1, bilinear=True))
    return sample


def _nearest_sampler(g: _Graph, layout: Layout, u, v, s0, fs):
    """Blender 4.5: four nearest-texel lookups per slice, blended bilinearly here."""
    n_s, h, w = layout.slices, layout.height, layout.width
    # Texel coordinates (centres at j + 1/2): x wraps in azimuth, y clamps.
    tx = g.math('SUBTRACT', g.math('MULTIPLY', u, float(w)), 0.5)
    tx0f = g.math('FLOOR', tx)
    fx = g.math('SUBTRACT', tx, tx0f)
    tx0 = g.math('WRAP', tx0f, float(w), 0.0)
    tx1 = g.math('WRAP', g.math('ADD', tx0f, 1.0), float(w), 0.0)
    ty = g.math('MINIMUM', g.math('MAXIMUM', g.math('SUBTRACT', g.math('MULTIPLY', v, float(h)),
                                                    0.5), 0.0), h - 1.0)
    ty0 = g.math('FLOOR', ty)
    fy = g.math('SUBTRACT', ty, ty0)
    ty1 = g.math('MINIMUM', g.math('ADD', ty0, 1.0), h - 1.0)
    total_w = float(n_s * w)
    vs = [g.math('DIVIDE', g.math('ADD', t, 0.5), float(h)) for t in (ty0, ty1)]

    def uvs(slice_socket):
        base = g.math('MULTIPLY', slice_socket, float(w))
        us = [g.math('DIVIDE', g.math('ADD', g.math('ADD', base, t), 0.5), total_w)
              for t in (tx0, tx1)]
        return [[g.combine(us[i], vs[j]) for i in range(2)] for j in range(2)]

    s1 = g.math('MINIMUM', g.math('ADD', s0, 1.0), n_s - 1.0)
    corners = [uvs(s0), uvs(s1)]

    def sample(image_node):
        per_slice = []
        for c in corners:
            rows = [g.mix(fx, g.lookup(image_node.outputs[0], c[j][0]),
                          g.lookup(image_node.outputs[0], c[j][1])) for j in range(2)]
            per_slice.append(g.mix(fy, rows[0], rows[1]))
        return g.mix(fs, per_slice[0], per_slice[1])
    return sample


def _compose(g: _Graph, gin, gout, log_transmittance, inscatter, d, near: float,
             background_depth: float, surface) -> None:
    """out = T * image + S (faded in below ``near``, none on the background).

    ``surface`` is 1 where the Position pass is not zero: every engine
    writes 0 there on the background, where EEVEE before 5.3 writes a Depth
    reconstructed from its depth buffer, 4.7 % short of a 100 km clip end
    with a 0.1 m clip start."""
    ng = g.tree
    # The T image holds ln T (exact between slices for a uniform stretch of air).
    if _V5:         # e^(ln T) per channel in one vector node
        t_vec = ng.nodes.new("ShaderNodeVectorMath")
        t_vec.operation = 'POWER'
        t_vec.inputs[0].default_value = (math.e, math.e, math.e)
        ng.links.new(log_transmittance, t_vec.inputs[1])
        transmittance = t_vec.outputs[0]
    else:
        log_t = ng.nodes.new("CompositorNodeSeparateColor")
        ng.links.new(log_transmittance, log_t.inputs[0])
        t_rgb = ng.nodes.new("CompositorNodeCombineColor")
        for i in range(3):
            ng.links.new(g.math('EXPONENT', log_t.outputs[i]), t_rgb.inputs[i])
        transmittance = t_rgb.outputs[0]
    # Weight: 0 on the background, d / near below near, else 1. Position 0 also
    # where there is no pass (Blender's viewport compositor gives passes to EEVEE only).
    fg = g.math('MULTIPLY', g.math('LESS_THAN', gin.outputs["Depth"], background_depth),
                surface)
    wgt = g.math('MULTIPLY', fg, g.math('DIVIDE', d, near, clamp=True))
    t_eff = g.mix(wgt, (1.0, 1.0, 1.0, 1.0), transmittance)
    s_eff = g.mix(g.math('MULTIPLY', wgt, gin.outputs["Alpha"]), (0.0, 0.0, 0.0, 1.0), inscatter)
    lit = g.mix(1.0, g.mix(1.0, gin.outputs["Image"], t_eff, 'MULTIPLY'), s_eff, 'ADD')
    # Keep the render's own alpha.
    sep = ng.nodes.new("CompositorNodeSeparateColor")
    comb = ng.nodes.new("CompositorNodeCombineColor")
    ng.links.new(lit, sep.inputs[0])
    for i in range(3):
        ng.links.new(sep.outputs[i], comb.inputs[i])
    ng.links.new(gin.outputs["Alpha"], comb.inputs[3])
    ng.links.new(comb.outputs[0], gout.inputs[0])


def new_group() -> bpy.types.NodeTree:
    ng = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
    ng[TAG] = ROLE_GROUP
    return ng


# ---------------------------------------------------------------------------
# Insertion and removal
# ---------------------------------------------------------------------------

def find_nodes(tree: bpy.types.NodeTree | None) -> list[bpy.types.Node]:
    """Skybake's aerial group nodes in ``tree``."""
    if tree is None:
        return []
    return [n for n in tree.nodes if n.get(TAG) == ROLE_NODE]


def _render_layers(tree, scene) -> list[bpy.types.Node]:
    return [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"
            and (n.scene is None or n.scene == scene)]


def _drive_camera(node: bpy.types.Node, tree: bpy.types.NodeTree, camera) -> None:
    """Plain (non-Python) drivers: the node's camera inputs follow the
    camera's world location."""
    for axis, name in enumerate(CAMERA_INPUTS):
        sock = node.inputs[name]
        path = sock.path_from_id("default_value")
        tree.driver_remove(path)
        fc = tree.driver_add(path)
        drv = fc.driver
        drv.type = 'AVERAGE'
        var = drv.variables.new()
        var.name = "loc"
        var.type = 'TRANSFORMS'
        target = var.targets[0]
        target.id = camera
        target.transform_type = ("LOC_X", "LOC_Y", "LOC_Z")[axis]
        target.transform_space = 'WORLD_SPACE'


def insert(scene: bpy.types.Scene, group: bpy.types.NodeTree) -> list[str]:
    """Route every Render Layers Image link of the scene's compositor
    through one Skybake group node each. Returns problems (one line each)."""
    restore = json.loads(scene.get(RESTORE_KEY, "{}"))
    first = RESTORE_KEY not in scene
    if first:
        layers = {vl.name: [vl.use_pass_position, vl.use_pass_z] for vl in scene.view_layers}
        restore["passes"] = layers
        restore["use_compositing"] = scene.render.use_compositing
    tree = _ensure_scene_tree(scene, restore)
    scene.render.use_compositing = True
    problems = []
    for rl in _render_layers(tree, scene):
        layer = scene.view_layers.get(rl.layer) or scene.view_layers[0]
        layer.use_pass_position = True
        layer.use_pass_z = True
        node = next((n for n in find_nodes(tree) if n.get("skybake_layers") == rl.name), None)
        if node is None:
            node = tree.nodes.new("CompositorNodeGroup")
            node[TAG] = ROLE_NODE
            node["skybake_layers"] = rl.name
            node.name = node.label = "Skybake Aerial"
            node.location = (rl.location.x + 250.0, rl.location.y + 120.0)
            node.width = 200.0
            node.node_tree = group
            kept = [(link.to_node.name, link.to_socket.identifier)
                    for link in rl.outputs["Image"].links]
            node[LINKS_KEY] = json.dumps(kept)
            for link in list(rl.outputs["Image"].links):
                to = link.to_socket
                tree.links.remove(link)
                tree.links.new(node.outputs[0], to)
            if not kept:
                problems.append(f"Render Layers {rl.name!r}: its Image output goes nowhere, "
                                f"so aerial perspective reaches no output")
        node.node_tree = group
        for out_name, in_name in (("Image", "Image"), ("Alpha", "Alpha"),
                                  ("Position", "Position"), ("Depth", "Depth")):
            tree.links.new(rl.outputs[out_name], node.inputs[in_name])
        if scene.camera is not None:
            _drive_camera(node, tree, scene.camera)
    scene[RESTORE_KEY] = json.dumps(restore)
    return problems


def remove(scene: bpy.types.Scene) -> None:
    """Undo :func:`insert` exactly: the artist's links back, Skybake's nodes,
    group, images and (if it made them) compositor tree gone, the passes and
    settings it changed back to what they were."""
    restore = json.loads(scene.get(RESTORE_KEY, "{}"))
    tree = scene.compositing_node_group if _V5 else scene.node_tree
    for node in find_nodes(tree):
        rl = tree.nodes.get(node.get("skybake_layers", ""))
        kept = json.loads(node.get(LINKS_KEY, "[]"))
        for sock in node.inputs:
            if sock.name in CAMERA_INPUTS:
                tree.driver_remove(sock.path_from_id("default_value"))
        tree.nodes.remove(node)
        if rl is None:
            continue
        for to_name, to_ident in kept:
            to_node = tree.nodes.get(to_name)
            to = next((s for s in to_node.inputs if s.identifier == to_ident), None) \
                if to_node is not None else None
            if to is not None:
                tree.links.new(rl.outputs["Image"], to)
    # The tree's animation data stays: Skybake's drivers are gone one by one above, and
    # whatever else it holds (the artist's action, NLA tracks, drivers) is theirs.
    for name, (pos, z) in restore.get("passes", {}).items():
        layer = scene.view_layers.get(name)
        if layer is not None:
            layer.use_pass_position, layer.use_pass_z = pos, z
    if "use_compositing" in restore:
        scene.render.use_compositing = restore["use_compositing"]
    if _V5 and restore.get("created_tree") and tree is not None and tree.get(TAG) == ROLE_TREE:
        scene.compositing_node_group = None
        bpy.data.node_groups.remove(tree)
    if not _V5 and restore.get("use_nodes") is False:
        scene.use_nodes = False
    if RESTORE_KEY in scene:
        del scene[RESTORE_KEY]
    drop_unused()


def drop_unused() -> None:
    """Remove Skybake's aerial groups and images that nothing uses any more."""
    for ng in [g for g in bpy.data.node_groups if g.get(TAG) == ROLE_GROUP]:
        if ng.users == 0:
            bpy.data.node_groups.remove(ng)
    for img in [i for i in bpy.data.images if i.get(TAG) in (ROLE_IMAGE_T, ROLE_IMAGE_S)]:
        if img.users == 0:
            bpy.data.images.remove(img)
