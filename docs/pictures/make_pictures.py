#!/usr/bin/env python3
"""raylit against Blender Cycles on five glTF assets: a contact sheet and the mean absolute sRGB difference.

  $BLENDER_PY docs/pictures/make_pictures.py --before OLD/raylit --after target/release/raylit

For each asset the script writes a derived .gltf into the work folder (--work) that gives both renderers
the same explicit camera and the same lights, renders it with every raylit binary given and with Cycles
(through the Blender harness's bl_render.py: direct light only, hard shadows, no world light, Standard
view transform), and then

  * prints Markdown tables, also written to OUT/results.md: the mean absolute sRGB difference of each
    raylit image against the Cycles image (0-255 scale, over all pixels and the three channels); the same
    and the signed mean difference over the covered pixels only (those not black in at least one of the
    images, so the black background does not dilute it); the wall time of every render,
  * writes OUT/contact_sheet.png: one row per asset, columns raylit before, raylit after, Cycles,
  * writes OUT/results.json with the numbers, the settings and the wall time of every render.

The derived files: an asset that has no camera gets raylit's automatic framing written out as a glTF
camera node (view.rs: looking at the centre of the bounds from direction (1, 0.6, 1.6), the bounding
sphere filling a 45 degree vertical field of view); an asset with no light gets raylit's default light
written out as a KHR_lights_punctual directional light of 1 lux along (-0.3, -1, -0.5). A file that has
a camera and lights gets nothing added. Buffers and images are reached through symbolic links next to
the derived file (a .glb's binary chunk is written out as a .bin), so nothing is copied.

Both sides run at the same resolution, thread count and exposure (EV 0: raylit's `--exposure 0 --tonemap
clamp` where the binary has those flags, which is also what an older binary writes; Cycles' Standard
view with exposure 0). Light units follow the harness: a white diffuse surface gets the same radiance in
both. Not matched, and left as it is: raylit's scene ambient 0.03 (always on; Cycles has no world light
here, so shadows are black in Cycles and dark grey in raylit).

Needs Pillow; the Cycles side needs a Python with bpy (the harness's README: CPython 3.11 venv with
`pip install bpy==5.0.1 pillow OpenEXR`). `--cycles-from DIR` reuses Cycles images from an earlier
run's work folder instead of rendering them again (they do not depend on raylit).
"""
import argparse
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import time

from PIL import Image, ImageChops, ImageDraw, ImageStat

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))

AUTO_DIR = (1.0, 0.6, 1.6)              # raylit view.rs, glTF axes
DEFAULT_LIGHT_DIR = (-0.3, -1.0, -0.5)  # raylit import/lights.rs
DEFAULT_LIGHT_LUX = 1.0


def assets(assets_dir):
    return [
        ("FlightHelmet", os.path.join(assets_dir, "FlightHelmet", "FlightHelmet.gltf")),
        ("DamagedHelmet", os.path.join(assets_dir, "DamagedHelmet", "DamagedHelmet.glb")),
        ("LightsPunctualLamp", os.path.join(assets_dir, "LightsPunctualLamp", "LightsPunctualLamp.gltf")),
        ("Suzanne", os.path.join(assets_dir, "Suzanne", "Suzanne.gltf")),
        ("default scene", os.path.join(REPO, "assets", "default", "default.glb")),
    ]


# ---- small vector and matrix helpers (glTF matrices are column-major lists of 16) ----

def norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def mat_mul(a, b):
    return [sum(a[k * 4 + r] * b[c * 4 + k] for k in range(4)) for c in range(4) for r in range(4)]


def mat_point(m, p):
    return tuple(m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r] for r in range(3))


def node_matrix(node):
    if "matrix" in node:
        return list(node["matrix"])
    t = node.get("translation", [0, 0, 0])
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = node.get("scale", [1, 1, 1])
    r = [1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w),
         2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
         2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)]
    return [r[0] * s[0], r[1] * s[0], r[2] * s[0], 0,
            r[3] * s[1], r[4] * s[1], r[5] * s[1], 0,
            r[6] * s[2], r[7] * s[2], r[8] * s[2], 0,
            t[0], t[1], t[2], 1]


def look_rotation(forward):
    """Quaternion (x, y, z, w) that turns -Z onto `forward`, +Y kept up (view.rs's construction)."""
    z = norm(tuple(-c for c in forward))
    x = norm(cross((0.0, 1.0, 0.0), z))
    y = cross(z, x)
    m00, m10, m20 = x
    m01, m11, m21 = y
    m02, m12, m22 = z
    tr = m00 + m11 + m22
    if tr > 0:
        s = 0.5 / math.sqrt(tr + 1.0)
        q = ((m21 - m12) * s, (m02 - m20) * s, (m10 - m01) * s, 0.25 / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    return list(norm(q))


# ---- derived files ----

def read_gltf(path):
    """(json, binary chunk or None)."""
    if not path.lower().endswith(".glb"):
        with open(path) as f:
            return json.load(f), None
    with open(path, "rb") as f:
        data = f.read()
    magic, _version, length = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67:
        raise SystemExit(f"{path}: not a GLB file")
    doc, blob, off = None, None, 12
    while off < length:
        clen, ctype = struct.unpack_from("<II", data, off)
        chunk = data[off + 8:off + 8 + clen]
        off += 8 + clen
        if ctype == 0x4E4F534A:
            doc = json.loads(chunk.decode("utf-8"))
        elif ctype == 0x004E4942 and blob is None:
            blob = chunk
    return doc, blob


def scene_bounds(doc):
    """World bounds of the default scene: each primitive's POSITION min/max box, its 8 corners through the
    node's world matrix (as the harness's world_bounds does for meshes that are not skinned)."""
    lo, hi = [math.inf] * 3, [-math.inf] * 3
    nodes = doc.get("nodes", [])
    scene = doc.get("scenes", [{}])[doc.get("scene", 0)]
    stack = [(i, [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]) for i in scene.get("nodes", [])]
    while stack:
        i, parent = stack.pop()
        node = nodes[i]
        world = mat_mul(parent, node_matrix(node))
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                acc = doc["accessors"][prim["attributes"]["POSITION"]]
                a, b = acc["min"], acc["max"]
                for cx in (a[0], b[0]):
                    for cy in (a[1], b[1]):
                        for cz in (a[2], b[2]):
                            p = mat_point(world, (cx, cy, cz))
                            for k in range(3):
                                lo[k], hi[k] = min(lo[k], p[k]), max(hi[k], p[k])
        stack.extend((c, world) for c in node.get("children", []))
    if lo[0] == math.inf:
        return [-1.0] * 3, [1.0] * 3
    return lo, hi


def auto_camera(lo, hi, aspect):
    """raylit's auto_frame (systems/src/render/view.rs) as a glTF camera and node."""
    center = [0.5 * (a + b) for a, b in zip(lo, hi)]
    radius = max(0.5 * math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi))), 1e-3)
    yfov = math.radians(45.0)
    half = min(0.5 * yfov, math.atan(math.tan(0.5 * yfov) * aspect))
    distance = radius / math.sin(half)
    d = norm(AUTO_DIR)
    eye = [c + k * distance for c, k in zip(center, d)]
    forward = norm([c - e for c, e in zip(center, eye)])
    camera = {"name": "comparison camera", "type": "perspective",
              "perspective": {"yfov": yfov, "znear": max(distance - radius, distance * 1e-4) * 0.5}}
    node = {"name": "comparison camera", "translation": eye, "rotation": look_rotation(forward)}
    return camera, node


def count_lights(doc):
    return sum(1 for n in doc.get("nodes", []) if "KHR_lights_punctual" in n.get("extensions", {}))


def derive(name, src, work, aspect):
    """Write work/derived/<name>/scene.gltf with an explicit camera and light; return (path, notes)."""
    doc, blob = read_gltf(src)
    has_camera = any("camera" in n for n in doc.get("nodes", []))
    has_lights = count_lights(doc) > 0
    out_dir = os.path.join(work, "derived", name.replace(" ", "_"))
    if os.path.isdir(out_dir):
        shutil.rmtree(out_dir)
    os.makedirs(out_dir)
    src_dir = os.path.dirname(os.path.abspath(src))
    for entry in os.listdir(src_dir):  # buffers and images by their relative URIs
        if entry != os.path.basename(src):
            os.symlink(os.path.join(src_dir, entry), os.path.join(out_dir, entry))
    if blob is not None:
        with open(os.path.join(out_dir, "glb_chunk.bin"), "wb") as f:
            f.write(blob)
        for buf in doc.get("buffers", []):
            if "uri" not in buf:
                buf["uri"] = "glb_chunk.bin"
                break
    notes = []
    scene = doc.setdefault("scenes", [{"nodes": []}])[doc.get("scene", 0)]
    nodes = doc.setdefault("nodes", [])
    if not has_camera:
        lo, hi = scene_bounds(doc)
        camera, node = auto_camera(lo, hi, aspect)
        doc.setdefault("cameras", []).append(camera)
        node["camera"] = len(doc["cameras"]) - 1
        nodes.append(node)
        scene.setdefault("nodes", []).append(len(nodes) - 1)
        notes.append("camera added (raylit's automatic framing)")
    if not has_lights:
        ext = doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})
        ext.setdefault("lights", []).append({"name": "comparison light", "type": "directional",
                                            "color": [1, 1, 1], "intensity": DEFAULT_LIGHT_LUX})
        nodes.append({"name": "comparison light", "rotation": look_rotation(norm(DEFAULT_LIGHT_DIR)),
                      "extensions": {"KHR_lights_punctual": {"light": len(ext["lights"]) - 1}}})
        scene.setdefault("nodes", []).append(len(nodes) - 1)
        used = doc.setdefault("extensionsUsed", [])
        if "KHR_lights_punctual" not in used:
            used.append("KHR_lights_punctual")
        notes.append("light added (raylit's default light: 1 lux directional)")
    path = os.path.join(out_dir, "scene.gltf")
    with open(path, "w") as f:
        json.dump(doc, f)
    return path, notes


# ---- renders ----

def run(cmd, log):
    t = time.perf_counter()
    with open(log, "w") as f:
        f.write(" ".join(cmd) + "\n")
        f.flush()
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        with open(log) as f:
            tail = f.read()[-3000:]
        raise SystemExit(f"command failed ({r.returncode}): {' '.join(cmd)}\n{tail}")
    return wall


def raylit_flags(binary):
    """Flags that pin the exposure and the tone map, where this binary knows them."""
    h = subprocess.run([binary, "render", "--help"], capture_output=True, text=True).stdout
    flags = []
    if "--exposure" in h:
        flags += ["--exposure", "0"]
    if "--tonemap" in h:
        flags += ["--tonemap", "clamp"]
    return flags


def render_raylit(binary, scene, out, a, log):
    cmd = [binary, "render", scene, "-o", out, "--width", str(a.width), "--height", str(a.height),
           "--threads", str(a.threads), "--spp", str(a.raylit_spp)] + raylit_flags(binary)
    return run(cmd, log)


def render_cycles(scene, out, a, log):
    cmd = [a.blender_py, os.path.join(a.harness, "bl_render.py"), scene, "--out", out,
           "--width", str(a.width), "--height", str(a.height), "--threads", str(a.threads),
           "--spp", str(a.cycles_spp), "--json", out + ".json"]
    return run(cmd, log)


def coverage(paths):
    """Mask (mode L, 255 = counted) of the pixels that are not black in at least one of the images."""
    mask = None
    for p in paths:
        r, g, b = Image.open(p).convert("RGB").split()
        m = ImageChops.lighter(r, ImageChops.lighter(g, b)).point(lambda v: 255 if v > 0 else 0)
        mask = m if mask is None else ImageChops.lighter(mask, m)
    return mask


def mean_abs_diff(p, q, mask=None):
    """Mean |p - q| over R, G and B on the 0-255 scale: over all pixels, or over those the mask keeps."""
    a, b = Image.open(p).convert("RGB"), Image.open(q).convert("RGB")
    if a.size != b.size:
        raise SystemExit(f"{p} and {q} differ in size")
    return sum(ImageStat.Stat(ImageChops.difference(a, b), mask).mean) / 3.0


# ---- contact sheet ----

def signed_mean(p, q, mask):
    """Mean of p - q over R, G and B on the 0-255 scale, over the pixels the mask keeps: positive = p brighter."""
    a, b = (ImageStat.Stat(Image.open(x).convert("RGB"), mask).mean for x in (p, q))
    return sum(x - y for x, y in zip(a, b)) / 3.0


def contact_sheet(rows, columns, out, cell_w):
    """rows: [(label lines, [image path or None per column])]."""
    first = next(p for _, ps in rows for p in ps if p)
    w0, h0 = Image.open(first).size
    cell_h = round(h0 * cell_w / w0)
    label_w, head_h, gap = 150, 20, 4
    width = label_w + len(columns) * (cell_w + gap)
    height = head_h + len(rows) * (cell_h + gap)
    sheet = Image.new("RGB", (width, height), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    for j, title in enumerate(columns):
        d.text((label_w + j * (cell_w + gap) + 4, 4), title, fill=(0, 0, 0))
    for i, (lines, paths) in enumerate(rows):
        y = head_h + i * (cell_h + gap)
        for k, line in enumerate(lines):
            d.text((6, y + 6 + 14 * k), line, fill=(0, 0, 0))
        for j, p in enumerate(paths):
            x = label_w + j * (cell_w + gap)
            if p is None:
                d.rectangle([x, y, x + cell_w - 1, y + cell_h - 1], fill=(128, 128, 128))
                d.text((x + 6, y + 6), "not rendered", fill=(255, 255, 255))
                continue
            im = Image.open(p).convert("RGB").resize((cell_w, cell_h), Image.LANCZOS)
            sheet.paste(im, (x, y))
    sheet.save(out, optimize=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", help="raylit binary with the previous material mapping")
    ap.add_argument("--after", help="raylit binary under test")
    ap.add_argument("--out", default=HERE, help="where contact_sheet.png, results.md and results.json go")
    ap.add_argument("--work", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "raylit-pictures"),
                    help="derived files, full-size renders and logs")
    ap.add_argument("--assets", default=os.environ.get("ASSETS", os.path.join(REPO, "..", "shared", "assets")))
    ap.add_argument("--harness", default=os.environ.get(
        "BLENDER_HARNESS", os.path.join(REPO, "..", "shared", "peers", "blender")))
    ap.add_argument("--blender-py", default=os.environ.get("BLENDER_PY", sys.executable))
    ap.add_argument("--cycles-from", help="reuse cycles_*.png from this earlier work folder")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--raylit-spp", type=int, default=16)
    ap.add_argument("--cycles-spp", type=int, default=64)
    ap.add_argument("--cell", type=int, default=320, help="contact sheet cell width")
    ap.add_argument("--only", help="comma-separated asset names")
    a = ap.parse_args()
    a.assets, a.harness = os.path.abspath(a.assets), os.path.abspath(a.harness)
    os.makedirs(a.work, exist_ok=True)
    os.makedirs(a.out, exist_ok=True)
    logs = os.path.join(a.work, "logs")
    os.makedirs(logs, exist_ok=True)
    binaries = [("before", a.before), ("after", a.after)]
    binaries = [(k, os.path.abspath(b)) for k, b in binaries if b]

    todo = assets(a.assets)
    if a.only:
        keep = {s.strip() for s in a.only.split(",")}
        todo = [t for t in todo if t[0] in keep]
    results = []
    for name, src in todo:
        key = name.replace(" ", "_")
        scene, notes = derive(name, src, a.work, a.width / a.height)
        row = {"asset": name, "source": os.path.basename(src), "derived": notes, "wall_s": {}, "mad": {}, "mad_covered": {},
               "bias_covered": {}}
        cyc = os.path.join(a.work, f"cycles_{key}.png")
        if a.cycles_from:
            shutil.copyfile(os.path.join(a.cycles_from, f"cycles_{key}.png"), cyc)
            row["wall_s"]["cycles"] = None  # not rendered in this run
        else:
            row["wall_s"]["cycles"] = render_cycles(scene, cyc, a, os.path.join(logs, f"cycles_{key}.log"))
            with open(cyc + ".json") as f:
                bl = json.load(f)
            row["cycles_render_call_s"] = bl["render_s"]
        pngs = {}
        for label, binary in binaries:
            pngs[label] = os.path.join(a.work, f"raylit_{label}_{key}.png")
            row["wall_s"][label] = render_raylit(binary, scene, pngs[label], a,
                                                 os.path.join(logs, f"raylit_{label}_{key}.log"))
        if not pngs:
            results.append(row)
            continue
        mask = coverage([cyc] + list(pngs.values()))
        row["covered_fraction"] = ImageStat.Stat(mask).mean[0] / 255.0
        for label, png in pngs.items():
            row["mad"][label] = mean_abs_diff(png, cyc)
            row["mad_covered"][label] = mean_abs_diff(png, cyc, mask)
            row["bias_covered"][label] = signed_mean(png, cyc, mask)
        print(f"{name}: " + ", ".join(f"{k} {v:.2f}" for k, v in row["mad"].items())
              + "  (wall s: " + ", ".join(f"{k} {v:.1f}" for k, v in row["wall_s"].items() if v is not None) + ")",
              file=sys.stderr, flush=True)
        results.append(row)

    # tables
    cell = lambda v: f"{v:.1f}" if v is not None else "—"  # noqa: E731
    signed = lambda v: f"{v:+.1f}" if v is not None else "—"  # noqa: E731
    lines = ["| asset | raylit before vs Cycles | raylit after vs Cycles | change |", "|---|---:|---:|---:|"]
    for r in results:
        b, f = r["mad"].get("before"), r["mad"].get("after")
        change = signed(f - b) if b is not None and f is not None else "—"
        lines.append(f"| {r['asset']} | {cell(b)} | {cell(f)} | {change} |")
    lines += ["", "On the covered pixels only (not black in at least one of the three images), with the signed mean "
              "(raylit − Cycles; positive: raylit brighter):", "",
              "| asset | covered | before: mean abs | after: mean abs | before: signed | after: signed |",
              "|---|---:|---:|---:|---:|---:|"]
    for r in results:
        cov = f"{100 * r['covered_fraction']:.0f} %" if "covered_fraction" in r else "—"
        mc, bc = r["mad_covered"], r["bias_covered"]
        lines.append(f"| {r['asset']} | {cov} | {cell(mc.get('before'))} | {cell(mc.get('after'))} | "
                     f"{signed(bc.get('before'))} | {signed(bc.get('after'))} |")
    lines += ["", "Wall time of each render in seconds (one process each: load, BVH or scene sync, render, PNG):", "",
              "| asset | Cycles | raylit before | raylit after |", "|---|---:|---:|---:|"]
    for r in results:
        w = r["wall_s"]
        lines.append(f"| {r['asset']} | {cell(w.get('cycles'))} | {cell(w.get('before'))} | {cell(w.get('after'))} |")
    table = "\n".join(lines)
    settings = {"width": a.width, "height": a.height, "threads": a.threads, "raylit_spp": a.raylit_spp,
                "cycles_spp": a.cycles_spp, "exposure_ev": 0, "tonemap": "clamp / Standard"}
    head = (f"Mean absolute sRGB difference against Cycles (0-255 codes, averaged over R, G, B and all pixels), "
            f"{a.width}x{a.height}, raylit {a.raylit_spp} spp, Cycles {a.cycles_spp} spp, "
            f"{a.threads} threads, EV 0.\n\n")
    with open(os.path.join(a.out, "results.md"), "w") as f:
        f.write(head + table + "\n")
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump({"settings": settings, "assets": results}, f, indent=1)
    print(head + table)

    rows = []
    for r in results:
        key = r["asset"].replace(" ", "_")
        paths = [os.path.join(a.work, f"raylit_{k}_{key}.png") if k in r["mad"] else None for k in ("before", "after")]
        paths.append(os.path.join(a.work, f"cycles_{key}.png"))
        label = [r["asset"], "mean |diff| vs Cycles:"]
        label += [f"  {k}: {r['mad'][k]:.1f}" for k in ("before", "after") if k in r["mad"]]
        if "covered_fraction" in r:
            label += [f"on the {100 * r['covered_fraction']:.0f} % covered:"]
            label += [f"  {k}: {r['mad_covered'][k]:.1f}" for k in ("before", "after") if k in r["mad"]]
        rows.append((label, paths))
    contact_sheet(rows, ["raylit, previous material mapping", "raylit, current", f"Blender Cycles ({a.cycles_spp} spp)"],
                  os.path.join(a.out, "contact_sheet.png"), a.cell)


if __name__ == "__main__":
    main()
