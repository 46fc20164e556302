#!/usr/bin/env python3
"""Writes raylit's built-in default scene, default.glb (embedded in the raylit binary).

Written for raylit (CC0-1.0). Geometry is generated here: a ground plane, a subdivided icosphere, a cube
and a small sphere, three coloured KHR_lights_punctual point lights and a perspective camera.
Run: python3 make_default_scene.py  (no dependencies beyond the standard library).
"""
import json, math, struct, os

def icosphere(sub):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [tuple(c / math.sqrt(sum(x * x for x in p)) for c in p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(sub):
        cache, nf = {}, []
        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = [(v[a][i] + v[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(x * x for x in p))
                v.append(tuple(x / n for x in p))
                cache[key] = len(v) - 1
            return cache[key]
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return v, list(v), f

def cube():
    pos, nrm, idx = [], [], []
    for axis in range(3):
        for sign in (-1, 1):
            n = [0, 0, 0]; n[axis] = sign
            u = [0, 0, 0]; u[(axis + 1) % 3] = 1
            w = [0, 0, 0]; w[(axis + 2) % 3] = 1
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append(tuple(n[i] + a * u[i] + b * w[i] for i in range(3)))
                nrm.append(tuple(n))
            quad = [(base, base + 1, base + 2), (base, base + 2, base + 3)]
            if sign < 0:
                quad = [(a, c, b) for a, b, c in quad]
            idx += quad
    return pos, nrm, idx

def plane(s):
    pos = [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)]
    return pos, [(0, 1, 0)] * 4, [(0, 2, 1), (0, 3, 2)]

buf = bytearray()
accessors, views, meshes = [], [], []

def add(data, fmt, count, comp, typ, minmax=None, target=None):
    while len(buf) % 4:
        buf.append(0)
    off = len(buf)
    for d in data:
        buf.extend(struct.pack(fmt, *d) if isinstance(d, tuple) else struct.pack(fmt, d))
    views.append({"buffer": 0, "byteOffset": off, "byteLength": len(buf) - off, **({"target": target} if target else {})})
    acc = {"bufferView": len(views) - 1, "componentType": comp, "count": count, "type": typ}
    if minmax:
        acc["min"], acc["max"] = minmax
    accessors.append(acc)
    return len(accessors) - 1

def mesh(name, geo, material):
    pos, nrm, tris = geo
    lo = [min(p[i] for p in pos) for i in range(3)]
    hi = [max(p[i] for p in pos) for i in range(3)]
    a_p = add(pos, "<3f", len(pos), 5126, "VEC3", (lo, hi), 34962)
    a_n = add(nrm, "<3f", len(nrm), 5126, "VEC3", None, 34962)
    a_i = add([i for t in tris for i in t], "<I", len(tris) * 3, 5125, "SCALAR", None, 34963)
    meshes.append({"name": name, "primitives": [{"attributes": {"POSITION": a_p, "NORMAL": a_n}, "indices": a_i, "material": material}]})
    return len(meshes) - 1

materials = [
    {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.78, 1], "metallicFactor": 0, "roughnessFactor": 0.9}},
    {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [0.85, 0.2, 0.15, 1], "metallicFactor": 0, "roughnessFactor": 0.35}},
    {"name": "blue", "pbrMetallicRoughness": {"baseColorFactor": [0.15, 0.3, 0.85, 1], "metallicFactor": 0, "roughnessFactor": 0.5}},
    {"name": "green", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.7, 0.25, 1], "metallicFactor": 0, "roughnessFactor": 0.2}},
]
m_floor = mesh("floor", plane(6), 0)
m_sphere = mesh("sphere", icosphere(3), 1)
m_cube = mesh("cube", cube(), 2)
m_small = mesh("small sphere", icosphere(2), 3)

lights = [
    {"name": "warm", "type": "point", "color": [1.0, 0.85, 0.6], "intensity": 14},
    {"name": "cool", "type": "point", "color": [0.5, 0.7, 1.0], "intensity": 8},
    {"name": "magenta", "type": "point", "color": [1.0, 0.4, 0.9], "intensity": 6},
]

def look_at_quat(eye, target):
    f = [target[i] - eye[i] for i in range(3)]
    n = math.sqrt(sum(x * x for x in f)); f = [x / n for x in f]
    z = [-x for x in f]
    up = [0, 1, 0]
    x = [up[1] * z[2] - up[2] * z[1], up[2] * z[0] - up[0] * z[2], up[0] * z[1] - up[1] * z[0]]
    n = math.sqrt(sum(c * c for c in x)); x = [c / n for c in x]
    y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
    m = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1) * 2
        return [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4]
    i = max(range(3), key=lambda k: m[k][k]); j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1 + m[i][i] - m[j][j] - m[k][k]) * 2
    q = [0, 0, 0, 0]
    q[i] = s / 4; q[j] = (m[j][i] + m[i][j]) / s; q[k] = (m[k][i] + m[i][k]) / s; q[3] = (m[k][j] - m[j][k]) / s
    return q

eye = [5.5, 3.6, 6.5]
nodes = [
    {"name": "floor", "mesh": m_floor},
    {"name": "sphere", "mesh": m_sphere, "translation": [-0.9, 1.0, 0.2]},
    {"name": "cube", "mesh": m_cube, "translation": [1.5, 0.7, -0.6], "rotation": [0, math.sin(0.3), 0, math.cos(0.3)], "scale": [0.7, 0.7, 0.7]},
    {"name": "small sphere", "mesh": m_small, "translation": [0.9, 0.45, 1.6], "scale": [0.45, 0.45, 0.45]},
    {"name": "warm light", "translation": [3.0, 5.0, 3.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    {"name": "cool light", "translation": [-4.0, 4.0, 1.5], "extensions": {"KHR_lights_punctual": {"light": 1}}},
    {"name": "magenta light", "translation": [0.5, 2.5, -3.5], "extensions": {"KHR_lights_punctual": {"light": 2}}},
    {"name": "camera", "camera": 0, "translation": eye, "rotation": look_at_quat(eye, [0.2, 0.7, 0.0])},
]
gltf = {
    "asset": {"version": "2.0", "generator": "raylit make_default_scene.py", "copyright": "CC0-1.0 (raylit)"},
    "extensionsUsed": ["KHR_lights_punctual"],
    "extensions": {"KHR_lights_punctual": {"lights": lights}},
    "scene": 0, "scenes": [{"name": "raylit default", "nodes": list(range(len(nodes)))}],
    "nodes": nodes, "meshes": meshes, "materials": materials,
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}}],
    "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(buf)}],
}
while len(buf) % 4:
    buf.append(0)
gltf["buffers"][0]["byteLength"] = len(buf)
js = json.dumps(gltf, separators=(",", ":")).encode()
while len(js) % 4:
    js += b" "
out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(buf))
out += struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(buf), 0x004E4942) + bytes(buf)
path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "default.glb")
with open(path, "wb") as f:
    f.write(out)
print(path, len(out), "bytes")
