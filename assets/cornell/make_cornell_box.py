#!/usr/bin/env python3
"""Writes cornell_box.gltf: the Cornell-style box of examples/bounce_light.rs as a glTF file.

Written for raylit (CC0-1.0). Run: python3 make_cornell_box.py (standard library only; writes
cornell_box.gltf beside this script, one self-contained JSON file with its buffer as a data: URI).

The scene, in metres, y up, as examples/bounce_light.rs builds it in code:
- the room [-1, 1] x [0, 2] x [-1, 1], open toward +z: floor, ceiling and back wall white (0.75),
  left wall (x = -1) red (0.63, 0.065, 0.05), right wall (x = +1) green (0.14, 0.45, 0.09); each wall
  one single-sided quad whose front faces into the room;
- a white block [-0.6, 0] x [0, 1.2] x [-0.5, 0.1], six outward faces (its bottom lies on the floor);
- a white KHR_lights_punctual point light of 4 cd at (0, 1.9, 0).

One mesh and one node per wall and for the block. Every vertex has a flat NORMAL, and TEXCOORD_1
lightmap UVs in [0, 1] without overlaps: a wall fills the whole square; the block's six faces lie on a
grid of 1/16 units (one unit = 0.2 m; 4 texels at 64x64), a unit apart, on texel boundaries for any
resolution that is a multiple of 16. TEXCOORD_0 repeats TEXCOORD_1 (Blender's glTF importer imports
TEXCOORD_1 only when TEXCOORD_0 is present too).

Materials: baseColorFactor = the albedo, metallic 0, roughness 1, and KHR_materials_specular with
specularFactor 0, so that the surface is purely Lambertian: raylit's metallic-roughness mapping then
gives diffuse reflectance = baseColorFactor exactly (without the extension the 4 % dielectric layer
would make it 0.96 x base + 0.04), the same as the Phong materials of the example.
"""
import base64
import json
import os
import struct

WHITE, RED, GREEN = (0.75, 0.75, 0.75), (0.63, 0.065, 0.05), (0.14, 0.45, 0.09)
LIGHT_POSITION, LIGHT_INTENSITY = (0.0, 1.9, 0.0), 4.0
BLOCK_LO, BLOCK_HI = (-0.6, 0.0, -0.5), (0.0, 1.2, 0.1)
UNIT = 1.0 / 16.0  # UV grid of the block's faces
METRES_PER_UNIT = 0.2


def add(p, q):
    return tuple(a + b for a, b in zip(p, q))


def scale(p, s):
    return tuple(a * s for a in p)


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def quad(o, a, b, uv0=(0.0, 0.0), uv_size=(1.0, 1.0)):
    """Corners o, o+a, o+a+b, o+b (front toward a x b, counter-clockwise seen from the front), as in
    examples/bounce_light.rs; lightmap UVs: o at uv0, a along u, b along v, over uv_size."""
    pos = [o, add(o, a), add(add(o, a), b), add(o, b)]
    n = cross(a, b)
    length = sum(c * c for c in n) ** 0.5
    n = scale(n, 1.0 / length)
    (u0, v0), (du, dv) = uv0, uv_size
    uv = [(u0, v0), (u0 + du, v0), (u0 + du, v0 + dv), (u0, v0 + dv)]
    return pos, [n] * 4, uv, [0, 1, 2, 0, 2, 3]


def block(lo, hi):
    """The block's six faces (the example's order and orientation), laid out on the UV grid."""
    d = (hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    x, y, z = scale(X, d[0]), scale(Y, d[1]), scale(Z, d[2])
    faces = [(lo, z, y), (add(lo, x), y, z), (lo, x, z), (add(lo, y), z, x), (lo, y, x), (add(lo, z), x, y)]
    # Grid cell (u, v) of each face's corner o, in units; a face of a x b metres takes
    # |a|/0.2 x |b|/0.2 units: 3x6, 6x3, 3x3, 3x3, 6x3, 3x6.
    cells = [(1, 1), (9, 1), (1, 9), (5, 9), (9, 5), (5, 1)]
    pos, nrm, uv, idx = [], [], [], []
    for (o, a, b), (cu, cv) in zip(faces, cells):
        la, lb = (sum(c * c for c in a) ** 0.5, sum(c * c for c in b) ** 0.5)
        size = (round(la / METRES_PER_UNIT) * UNIT, round(lb / METRES_PER_UNIT) * UNIT)
        p, n, t, i = quad(o, a, b, (cu * UNIT, cv * UNIT), size)
        base = len(pos)
        pos += p
        nrm += n
        uv += t
        idx += [base + k for k in i]
    return pos, nrm, uv, idx


def uv_rects_disjoint(uvs, idx):
    """Checks that the quads (four corners each) of a mesh's UVs do not overlap and lie in [0, 1]."""
    rects = []
    for q in range(0, len(uvs), 4):
        us, vs = [p[0] for p in uvs[q:q + 4]], [p[1] for p in uvs[q:q + 4]]
        rects.append((min(us), min(vs), max(us), max(vs)))
    for r in rects:
        assert 0.0 <= r[0] < r[2] <= 1.0 and 0.0 <= r[1] < r[3] <= 1.0, r
    for i, a in enumerate(rects):
        for b in rects[i + 1:]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (a, b)


def main():
    objects = [
        ("floor", quad((-1.0, 0.0, -1.0), scale(Z, 2.0), scale(X, 2.0)), 0),
        ("ceiling", quad((-1.0, 2.0, -1.0), scale(X, 2.0), scale(Z, 2.0)), 0),
        ("back", quad((-1.0, 0.0, -1.0), scale(X, 2.0), scale(Y, 2.0)), 0),
        ("left", quad((-1.0, 0.0, -1.0), scale(Y, 2.0), scale(Z, 2.0)), 1),
        ("right", quad((1.0, 0.0, -1.0), scale(Z, 2.0), scale(Y, 2.0)), 2),
        ("block", block(BLOCK_LO, BLOCK_HI), 0),
    ]
    blob = bytearray()
    views, accessors, meshes, nodes = [], [], [], []

    def push(data, fmt, count, gl_type, component, target, minmax=None):
        while len(blob) % 4:
            blob.append(0)
        offset = len(blob)
        for item in data:
            blob.extend(struct.pack("<" + fmt, *(item if isinstance(item, tuple) else (item,))))
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob) - offset, "target": target})
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": gl_type}
        if minmax:
            acc["min"], acc["max"] = minmax
        accessors.append(acc)
        return len(accessors) - 1

    for name, (pos, nrm, uv, idx), material in objects:
        uv_rects_disjoint(uv, idx)
        bounds = ([min(p[k] for p in pos) for k in range(3)], [max(p[k] for p in pos) for k in range(3)])
        p = push(pos, "3f", len(pos), "VEC3", 5126, 34962, bounds)
        n = push(nrm, "3f", len(nrm), "VEC3", 5126, 34962)
        t = push(uv, "2f", len(uv), "VEC2", 5126, 34962)
        i = push(idx, "H", len(idx), "SCALAR", 5123, 34963)
        attributes = {"POSITION": p, "NORMAL": n, "TEXCOORD_0": t, "TEXCOORD_1": t}
        meshes.append({"name": name, "primitives": [{"attributes": attributes, "indices": i, "material": material}]})
        nodes.append({"name": name, "mesh": len(meshes) - 1})
    nodes.append({"name": "light", "translation": list(LIGHT_POSITION), "extensions": {"KHR_lights_punctual": {"light": 0}}})

    def material(name, albedo):
        return {
            "name": name,
            "pbrMetallicRoughness": {"baseColorFactor": list(albedo) + [1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
            "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}},
        }

    doc = {
        "asset": {"version": "2.0", "generator": "raylit assets/cornell/make_cornell_box.py"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_specular"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "light", "type": "point", "color": [1.0, 1.0, 1.0], "intensity": LIGHT_INTENSITY}]}},
        "scene": 0,
        "scenes": [{"name": "cornell box", "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [material("white", WHITE), material("red", RED), material("green", GREEN)],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}],
    }
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cornell_box.gltf")
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"wrote {out} ({len(meshes)} meshes, {len(blob)} buffer bytes)")


if __name__ == "__main__":
    main()
