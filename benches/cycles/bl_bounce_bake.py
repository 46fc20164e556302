#!/usr/bin/env python3
"""Blender (Cycles) side of the bounce-bake comparison: one lightmap per mesh over TEXCOORD_1.

A tool run by hand, never by the build or the tests (raylit does not depend on Blender):

  $BLENDER_PY bl_bounce_bake.py SCENE.gltf --outdir DIR --samples N --bounces B
              [--resolution 64] [--threads 2] [--seed 0] [--margin 2] [--clamp-indirect 0] [--json FILE]

BLENDER_PY is a CPython 3.11 with `pip install bpy==5.0.1 OpenEXR "numpy<2"` (bounce_bake.py
beside this file drives it; see there).

What it sets up, so that a texel holds what `raylit bake --kind irradiance --bounces B` holds:
- The glTF is imported with lighting mode RAW (a point light's W = the file's candela) and every
  point or spot light's power is multiplied by 4 pi^2, radius 0: a Cycles point light of power P
  gives a Lambertian surface the radiance albedo P cos / (4 pi^2 d^2); raylit's value is
  albedo I cos / d^2 (no 1/pi, module doc of src/bake/bounce.rs), so P = 4 pi^2 I makes them equal.
- Every material is replaced by a plain Diffuse BSDF (Lambert, roughness 0) of the glTF base colour:
  the file's materials are Lambertian (metallic 0, roughness 1, KHR_materials_specular 0), and a
  Principled BSDF would add a specular layer and change the diffuse albedo.
- Bake type DIFFUSE, pass_filter {DIRECT, INDIRECT}, no COLOR: the diffuse light divided by the
  diffuse colour, (1/pi) * integral of L_in cos, which on raylit's scale is its irradiance E.
- Bounces: Cycles counts a bounce at every scattering after the bake point, and does next-event
  estimation at every vertex up to max_bounces, so diffuse_bounces = max_bounces = B gives paths of
  B surfaces after the bake point, each with its direct light: raylit's --bounces B. B = 0 is
  direct light only. Glossy, transmission, volume and transparent bounces 0; min_light_bounces = B
  (no Russian roulette within the B bounces); clamping off (sample_clamp_direct/indirect 0, where
  Blender's default clamps indirect samples at 10: --clamp-indirect 10 shows what that costs);
  light_sampling_threshold 0.
- Samples N, no adaptive sampling, no denoiser, CPU, FIXED threads, seed fixed, no world (black sky).
  Cycles' bake takes sample 0 at the texel centre and jitters later samples uniformly over the texel
  (a box average); raylit samples the texel centre (--supersample 1).
- Margin 2 texels, EXTEND (raylit's --dilate 2): the comparison only reads covered texels anyway.

Writes DIR/<object>.exr (linear RGBA f32, row 0 = v 0 = top, as raylit writes them; with the OpenEXR
module, since Blender 5.0.1's Image.save() of a float image to OPEN_EXR stores sRGB-encoded values)
and prints one line "CYCLES_BAKE {json}": the times of `import bpy`, the glTF import, the set-up and
the bake call (bake_s: bpy.ops.object.bake over all objects), and what was set.
"""
import argparse
import json
import math
import os
import sys
import time

_t = time.perf_counter()
import bpy  # noqa: E402

BPY_IMPORT_S = time.perf_counter() - _t


def base_color(material):
    """The linear base colour of an imported glTF material (its Principled BSDF's Base Color)."""
    if material is None or material.node_tree is None:
        return (0.8, 0.8, 0.8)
    for node in material.node_tree.nodes:
        if node.type == "BSDF_PRINCIPLED":
            inp = node.inputs["Base Color"]
            if inp.is_linked:
                raise SystemExit(f"material {material.name}: textured base colour, not supported here")
            return tuple(inp.default_value[:3])
    raise SystemExit(f"material {material.name}: no Principled BSDF")


def diffuse_material(name, color, image):
    """A material of one Diffuse BSDF of `color` and an (unconnected) image node, the bake target."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    for n in nodes:
        n.select = False
    tex.select = True
    nodes.active = tex
    return mat


def write_exr(image, path):
    import numpy as np
    import OpenEXR

    w, h = image.size
    px = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    px = np.ascontiguousarray(px.reshape(h, w, 4)[::-1])  # Blender's rows run bottom-up
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGBA": px}) as f:
        f.write(path)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--outdir", required=True)
    ap.add_argument("--samples", type=int, required=True)
    ap.add_argument("--bounces", type=int, required=True)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--margin", type=int, default=2)
    ap.add_argument("--clamp-indirect", type=float, default=0.0, help="Cycles' indirect sample clamp (0: off; Blender's default is 10)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    res = {"blender": bpy.app.version_string, "samples": a.samples, "bounces": a.bounces, "clamp_indirect": a.clamp_indirect,
           "resolution": a.resolution, "threads": a.threads, "seed": a.seed, "bpy_import_s": BPY_IMPORT_S}

    bpy.ops.wm.read_factory_settings(use_empty=True)
    t = time.perf_counter()
    r = bpy.ops.import_scene.gltf(filepath=os.path.abspath(a.scene), export_import_convert_lighting_mode="RAW")
    res["gltf_import_s"] = time.perf_counter() - t
    if "FINISHED" not in r:
        raise SystemExit(f"glTF import failed: {r}")

    t = time.perf_counter()
    sc = bpy.context.scene
    lights = []
    for o in sc.objects:
        if o.type == "LIGHT":
            if o.data.type not in ("POINT", "SPOT"):
                raise SystemExit(f"light {o.name}: {o.data.type} is not converted by this script")
            o.data.shadow_soft_size = 0.0
            o.data.energy *= 4.0 * math.pi ** 2
            lights.append({"name": o.name, "watts": o.data.energy, "location": list(o.location)})
    res["lights"] = lights

    targets = []
    for o in sc.objects:
        o.select_set(False)
    for o in sorted((o for o in sc.objects if o.type == "MESH"), key=lambda o: o.name):
        layers = o.data.uv_layers
        if len(layers) < 2:
            raise SystemExit(f"{o.name}: {len(layers)} UV maps; TEXCOORD_1 needs TEXCOORD_0 beside it")
        lightmap_uv = layers[1]  # the importer's second UV map is TEXCOORD_1
        layers.active = lightmap_uv
        color = base_color(o.material_slots[0].material if o.material_slots else None)
        img = bpy.data.images.new(o.name + "_lightmap", a.resolution, a.resolution, alpha=True, float_buffer=True)
        mat = diffuse_material(o.name + "_diffuse", color, img)
        o.data.materials.clear()
        o.data.materials.append(mat)
        o.select_set(True)
        targets.append((o, img, lightmap_uv.name, color))
    if not targets:
        raise SystemExit("no mesh to bake")
    bpy.context.view_layer.objects.active = targets[0][0]
    res["objects"] = {o.name: {"uv_map": uv, "albedo": list(c)} for o, _, uv, c in targets}

    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = a.samples
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.seed = a.seed
    cy.use_animated_seed = False
    cy.max_bounces = a.bounces
    cy.diffuse_bounces = a.bounces
    cy.glossy_bounces = cy.transmission_bounces = cy.volume_bounces = cy.transparent_max_bounces = 0
    cy.min_light_bounces = a.bounces
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = a.clamp_indirect
    cy.light_sampling_threshold = 0.0
    sc.render.threads_mode = "FIXED"
    sc.render.threads = a.threads
    sc.world = None
    bake = sc.render.bake
    bake.margin = a.margin
    bake.margin_type = "EXTEND"
    bake.use_clear = True
    bake.target = "IMAGE_TEXTURES"
    res["setup_s"] = time.perf_counter() - t

    t = time.perf_counter()
    r = bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "INDIRECT"}, margin=a.margin,
                            margin_type="EXTEND", use_clear=True, target="IMAGE_TEXTURES")
    res["bake_s"] = time.perf_counter() - t
    if "FINISHED" not in r:
        raise SystemExit(f"bake failed: {r}")

    os.makedirs(a.outdir, exist_ok=True)
    for o, img, _, _ in targets:
        write_exr(img, os.path.join(a.outdir, o.name + ".exr"))
    line = json.dumps(res)
    print("CYCLES_BAKE " + line, flush=True)
    if a.json:
        with open(a.json, "w") as f:
            f.write(line + "\n")


if __name__ == "__main__":
    main()
