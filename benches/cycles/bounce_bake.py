#!/usr/bin/env python3
"""raylit's bounce-light bake against Blender Cycles' bake: run time and error against a reference.

A tool run by hand; the build and the tests never need Blender. It needs a Python with numpy and
OpenEXR, and Blender as a Python module for the Cycles side; the same interpreter serves both:

  python3.11 -m venv "$TMPDIR/bpy-venv"
  "$TMPDIR/bpy-venv/bin/pip" install bpy==5.0.1 OpenEXR "numpy<2"
  cargo build --release
  "$TMPDIR/bpy-venv/bin/python" benches/cycles/bounce_bake.py --out "$TMPDIR/cycles-bake" --cycles-reference 4096
  "$TMPDIR/bpy-venv/bin/python" benches/cycles/bounce_bake.py --out "$TMPDIR/cycles-bake" \
      --parts timed --first-round 2 --rounds 2

(the figures of docs/baking-cycles.md: the reference, the checks, two timed rounds and a 4096-sample
Cycles bake; then two more timed rounds into the same folder).

Options: --scene (assets/cornell/cornell_box.gltf), --raylit (target/release/raylit), --resolution
(64), --samples (16,64,256,1024), --rounds (2: timed rounds for samples up to 256; larger counts run
in the first round of a call only), --first-round (0; more rounds into the same OUT), --reference
(4096 raylit paths), --cycles-reference (0: none; else a Cycles bake at that many samples, for the
bias check), --bounces (2), --threads (2), --parts (reference,checks,timed,cycles-reference: which
runs to do; a later call appends to the same OUT).

Per run, one process: `raylit bake SCENE -o DIR --resolution R --bounces B --bounce-samples N
--threads THREADS`
and `bl_bounce_bake.py SCENE --outdir DIR --samples N --bounces B --resolution R --threads THREADS`
(set-up and bounce-count equivalence in its doc). Within a round raylit and Cycles alternate, the
first of the pair alternating too, so that load from other processes falls on both alike.

Texels compared: those whose centre lies inside one of the mesh's TEXCOORD_1 triangles (both bakers
sample those; dilated margins are left out) and whose world point is not inside the bounding box of
another mesh with volume, or on its faces (floor texels under the block: raylit's leak probes give
some of them their neighbours' light, Cycles bakes them black). The error of a bake against the reference is the RMS,
over those texels and the three channels where the reference exceeds 1e-4, of (value - ref) / ref,
as examples/bounce_light.rs computes it.

Checks before the timed runs (part "checks"):
- direct light: raylit --bounces 0 against Cycles bounces 0 at 1 sample (both at the texel centre);
  and raylit --bounces 0 --supersample 8 (the texel's mean) against Cycles bounces 0 at 256 samples
  (Cycles jitters its samples over the texel);
- bounce count: raylit and Cycles at the bounce counts 1 and 2 other than --bounces, 256 samples
  (the timed runs give --bounces itself).

--summary rewrites OUT/summary.md from the runs already in OUT.

Writes OUT/runs.jsonl (one line per run: tool, settings, wall and CPU seconds, Cycles' own times,
per-object mean and error), OUT/summary.md (the tables), and the maps under OUT/maps/.
"""
import argparse
import base64
import json
import math
import os
import resource
import subprocess
import sys
import time

import numpy as np
import OpenEXR

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


# --- the texels to compare: TEXCOORD_1 coverage and world positions from the glTF file -------------
def read_gltf(path):
    with open(path, "rb") as f:
        doc = json.load(f)
    blobs = []
    for b in doc["buffers"]:
        uri = b["uri"]
        if uri.startswith("data:"):
            blobs.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(os.path.dirname(path), uri), "rb") as f:
                blobs.append(f.read())
    return doc, blobs


def accessor(doc, blobs, i):
    acc = doc["accessors"][i]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    if view.get("byteStride", 0) not in (0, width * np.dtype(dtype).itemsize):
        raise SystemExit("interleaved accessors are not read by this script")
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    a = np.frombuffer(blobs[view["buffer"]], dtype, acc["count"] * width, start)
    return a.reshape(acc["count"], width) if width > 1 else a


def node_matrices(doc):
    """World matrix per node index (translation / rotation / scale or matrix, through the scene)."""
    def local(n):
        if "matrix" in n:
            return np.array(n["matrix"], float).reshape(4, 4).T
        t, (x, y, z, w), s = n.get("translation", [0, 0, 0]), n.get("rotation", [0, 0, 0, 1]), n.get("scale", [1, 1, 1])
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        m = np.eye(4)
        m[:3, :3] = r * np.array(s)
        m[:3, 3] = t
        return m
    out = {}
    def walk(i, parent):
        m = parent @ local(doc["nodes"][i])
        out[i] = m
        for c in doc["nodes"][i].get("children", []):
            walk(c, m)
    for i in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        walk(i, np.eye(4))
    return out


def texel_masks(scene, resolution):
    """Per mesh node name: (mask of texels to compare, world position per texel)."""
    doc, blobs = read_gltf(scene)
    worlds = node_matrices(doc)
    c = (np.arange(resolution) + 0.5) / resolution
    u, v = np.meshgrid(c, c)  # row = v (row 0 = v 0), column = u
    maps, boxes = {}, {}
    for i, world in worlds.items():
        node = doc["nodes"][i]
        if "mesh" not in node:
            continue
        covered = np.zeros((resolution, resolution), bool)
        position = np.zeros((resolution, resolution, 3))
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for prim in doc["meshes"][node["mesh"]]["primitives"]:
            att = prim["attributes"]
            p = accessor(doc, blobs, att["POSITION"]).astype(float)
            p = p @ world[:3, :3].T + world[:3, 3]
            t = accessor(doc, blobs, att["TEXCOORD_1"]).astype(float)
            idx = accessor(doc, blobs, prim["indices"]).reshape(-1, 3)
            lo, hi = np.minimum(lo, p.min(0)), np.maximum(hi, p.max(0))
            for a, b, d in idx:
                (ua, va), (ub, vb), (ud, vd) = t[a], t[b], t[d]
                den = (vb - vd) * (ua - ud) + (ud - ub) * (va - vd)
                if abs(den) < 1e-12:
                    continue
                l1 = ((vb - vd) * (u - ud) + (ud - ub) * (v - vd)) / den
                l2 = ((vd - va) * (u - ud) + (ua - ud) * (v - vd)) / den
                l3 = 1 - l1 - l2
                inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9) & ~covered
                covered |= inside
                position[inside] = (l1[inside, None] * p[a] + l2[inside, None] * p[b] + l3[inside, None] * p[d])
        name = node.get("name", f"node{i}")
        maps[name] = (covered, position)
        if np.all(hi - lo > 1e-6):
            boxes[name] = (lo, hi)
    for name, (covered, position) in maps.items():
        for other, (lo, hi) in boxes.items():
            if other != name:
                within = np.all((position > lo - 1e-4) & (position < hi + 1e-4), axis=2)
                strictly = ((position > lo + 1e-4) & (position < hi - 1e-4)).sum(axis=2) >= 2
                covered &= ~(within & strictly)  # inside, or on a face of, the box
    return {k: m for k, (m, _) in maps.items()}


def read_map(path):
    with OpenEXR.File(path) as f:
        return np.array(f.channels()["RGBA"].pixels[..., :3], dtype=np.float64)


# --- runs --------------------------------------------------------------------------------------------
def run(cmd, env=None):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return p.stdout, wall, cpu


def raylit(a, out, bounces, samples, supersample=1):
    cmd = [a.raylit, "bake", a.scene, "-o", out, "--resolution", str(a.resolution), "--bounces", str(bounces)]
    if bounces:
        cmd += ["--bounce-samples", str(samples)]
    if supersample > 1:
        cmd += ["--supersample", str(supersample)]
    cmd += ["--threads", str(a.threads)]
    _, wall, cpu = run(cmd, dict(os.environ))
    return {"tool": "raylit", "bounces": bounces, "samples": samples, "supersample": supersample,
            "wall_s": wall, "cpu_s": cpu, "dir": out, "command": " ".join(cmd[1:])}


def cycles(a, out, bounces, samples, seed=0):
    cmd = [sys.executable, os.path.join(HERE, "bl_bounce_bake.py"), a.scene, "--outdir", out, "--samples", str(samples),
           "--bounces", str(bounces), "--resolution", str(a.resolution), "--threads", str(a.threads), "--seed", str(seed)]
    text, wall, cpu = run(cmd)
    line = next(l for l in text.splitlines() if l.startswith("CYCLES_BAKE "))
    res = json.loads(line[len("CYCLES_BAKE "):])
    return {"tool": "cycles", "bounces": bounces, "samples": samples, "seed": seed, "wall_s": wall, "cpu_s": cpu,
            "bake_s": res["bake_s"], "gltf_import_s": res["gltf_import_s"], "bpy_import_s": res["bpy_import_s"],
            "dir": out, "command": "bl_bounce_bake.py " + " ".join(cmd[3:])}


class Compare:
    def __init__(self, masks):
        self.masks = masks

    def stats(self, d, ref=None):
        """Per object and overall: mean texel (channel mean) and RMS relative error against ref."""
        out, all_v, all_sq = {}, [], []
        for name, m in self.masks.items():
            x = read_map(os.path.join(d, name + ".exr"))[m]
            s = {"texels": int(m.sum()), "mean": float(x.mean())}
            all_v.append(x)
            if ref is not None:
                r = read_map(os.path.join(ref, name + ".exr"))[m]
                ok = r > 1e-4
                rel = ((x - r)[ok] / r[ok])
                s["rms_rel"] = float(np.sqrt(np.mean(rel ** 2)))
                s["max_rel"] = float(np.abs(rel).max())
                s["rms_abs"] = float(np.sqrt(np.mean((x - r) ** 2)))
                all_sq.append(rel ** 2)
            out[name] = s
        tot = {"texels": int(sum(len(v) for v in all_v)), "mean": float(np.concatenate(all_v).mean())}
        if all_sq:
            sq = np.concatenate(all_sq)
            tot["rms_rel"] = float(np.sqrt(sq.mean()))
        out["all"] = tot
        return out


# --- the tables -------------------------------------------------------------------------------------
def summarize(a):
    """OUT/summary.md from OUT/runs.jsonl and the maps (the runs are not repeated)."""
    runs = [json.loads(l) for l in open(os.path.join(a.out, "runs.jsonl"))]
    masks = texel_masks(a.scene, a.resolution)
    cmp = Compare(masks)
    maps = lambda name: os.path.join(a.out, "maps", name)
    ref = next(r for r in runs if r["kind"] == "reference" and r["tool"] == "raylit")
    ref_dir, ref_n, B = ref["dir"], ref["samples"], ref["bounces"]
    L = [f"Scene {os.path.relpath(a.scene, REPO)}, {a.resolution}x{a.resolution} per object, bounces {B}, "
         f"{a.threads} threads; reference: raylit at {ref_n} paths ({ref['wall_s']:.0f} s wall, "
         f"{ref['cpu_s']:.0f} s CPU). Errors: RMS relative error over the compared texels and channels.", ""]

    checks = [r for r in runs if r["kind"] == "check" and "against" in r]
    if checks:
        L += ["| check | compared with | mean | other's mean | RMS rel. difference | max rel. difference |",
              "|---|---|---:|---:|---:|---:|"]
        for r in checks:
            st = cmp.stats(r["dir"], maps(r["against"]))
            o = cmp.stats(maps(r["against"]))
            mx = max(v.get("max_rel", 0) for k, v in st.items() if k != "all")
            name = f"{r['tool']} B={r['bounces']} N={r['samples']}" + (f" ss{r['supersample']}" if r.get("supersample", 1) > 1 else "")
            L.append(f"| {name} | {r['against']} | {st['all']['mean']:.4f} | {o['all']['mean']:.4f} | "
                     f"{100 * st['all']['rms_rel']:.3f} % | {100 * mx:.3f} % |")
        L.append("")

    timed = [r for r in runs if r["kind"] == "timed"]
    counts = sorted({r["samples"] for r in timed})
    med = lambda xs: float(np.median(xs)) if xs else float("nan")
    rng = lambda xs: f"{med(xs):.2f} ({min(xs):.2f}–{max(xs):.2f})" if len(xs) > 1 else f"{xs[0]:.2f}"
    L += ["Times: median (min–max) over the rounds; ratios are per round (raylit and Cycles run back to back), "
          "then the median and range.", "",
          "| samples | raylit wall s | raylit CPU s | raylit error | Cycles bake call s | Cycles wall s | Cycles CPU s | "
          "Cycles error | Cycles bake call / raylit wall | Cycles CPU / raylit CPU | rounds |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n in counts:
        rl = sorted((r for r in timed if r["samples"] == n and r["tool"] == "raylit"), key=lambda r: r["round"])
        cy = sorted((r for r in timed if r["samples"] == n and r["tool"] == "cycles"), key=lambda r: r["round"])
        ratios = [c["bake_s"] / r["wall_s"] for r, c in zip(rl, cy)]
        cpu_ratios = [c["cpu_s"] / r["cpu_s"] for r, c in zip(rl, cy)]
        L.append(f"| {n} | {rng([r['wall_s'] for r in rl])} | {rng([r['cpu_s'] for r in rl])} | "
                 f"{100 * rl[0]['stats']['all']['rms_rel']:.1f} % | {rng([c['bake_s'] for c in cy])} | "
                 f"{rng([c['wall_s'] for c in cy])} | {rng([c['cpu_s'] for c in cy])} | "
                 f"{100 * cy[0]['stats']['all']['rms_rel']:.1f} % | {rng(ratios)} | {rng(cpu_ratios)} | {len(rl)} |")
    L.append("")

    cyref = [r for r in runs if r["kind"] == "reference" and r["tool"] == "cycles"]
    if cyref:
        # Noise alone: each tool against its own converged bake (no texel-filter or bias difference).
        c_dir, c_n = cyref[0]["dir"], cyref[0]["samples"]
        L += [f"| samples | raylit against raylit {ref_n} | Cycles against Cycles {c_n} | "
              f"Cycles against raylit {ref_n} |", "|---:|---:|---:|---:|"]
        for n in counts:
            rl = next(r for r in timed if r["samples"] == n and r["tool"] == "raylit")
            cy = next(r for r in timed if r["samples"] == n and r["tool"] == "cycles")
            L.append(f"| {n} | {100 * rl['stats']['all']['rms_rel']:.1f} % | "
                     f"{100 * cmp.stats(cy['dir'], c_dir)['all']['rms_rel']:.1f} % | {100 * cy['stats']['all']['rms_rel']:.1f} % |")
        L.append(f"| {c_n} (the other's reference) | {100 * cmp.stats(ref_dir, c_dir)['all']['rms_rel']:.1f} % "
                 f"(raylit {ref_n} against Cycles {c_n}) | | |")
        L.append("")

    # Per object: means, errors at each count, and the converged means with their standard errors.
    top = max(counts)
    cy_conv = cyref[0] if cyref else next(r for r in timed if r["samples"] == top and r["tool"] == "cycles")
    rl_top = next(r for r in timed if r["samples"] == top and r["tool"] == "raylit")
    objects = list(masks)

    def channel_mean(d, name):
        return read_map(os.path.join(d, name + ".exr"))[masks[name]].mean(axis=1)

    def standard_error(d_low, n_low, d_high, n_high, name):
        """Standard error of the object's mean texel in the n_high bake: from the per-texel noise of
        the same tool's n_low bake (its difference from the n_high one), scaled by sqrt(n_low/n_high)."""
        dx = channel_mean(d_low, name) - channel_mean(d_high, name)
        sigma_low = math.sqrt(np.mean(dx ** 2) / (1 + n_low / n_high))
        return sigma_low * math.sqrt(n_low / n_high) / math.sqrt(len(dx))

    low = 256 if 256 in counts else counts[-1]
    rl_low = next(r for r in timed if r["samples"] == low and r["tool"] == "raylit")
    cy_low = next(r for r in timed if r["samples"] == low and r["tool"] == "cycles")
    direct_rl, direct_cy = maps("raylit_B0"), maps("cycles_B0_N256")
    have_direct = os.path.isdir(direct_rl) and os.path.isdir(direct_cy)
    L += [f"| object | texels | raylit {ref_n} mean | Cycles {cy_conv['samples']} mean | difference | "
          f"standard error of the difference | direct light only: Cycles 256 − raylit |"
          + "".join(f" raylit / Cycles error at {n} |" for n in counts),
          "|---|---:|---:|---:|---:|---:|---:|" + "---:|" * len(counts)]
    for name in objects + ["all"]:
        if name == "all":
            pick = lambda d: np.concatenate([channel_mean(d, o) for o in objects])
            texels = sum(int(masks[o].sum()) for o in objects)
            se_r = math.sqrt(sum((standard_error(rl_low["dir"], low, ref_dir, ref_n, o) * masks[o].sum()) ** 2 for o in objects)) / texels
            se_c = math.sqrt(sum((standard_error(cy_low["dir"], low, cy_conv["dir"], cy_conv["samples"], o) * masks[o].sum()) ** 2 for o in objects)) / texels
        else:
            pick = lambda d: channel_mean(d, name)
            texels = int(masks[name].sum())
            se_r = standard_error(rl_low["dir"], low, ref_dir, ref_n, name)
            se_c = standard_error(cy_low["dir"], low, cy_conv["dir"], cy_conv["samples"], name)
        mr, mc = pick(ref_dir).mean(), pick(cy_conv["dir"]).mean()
        se = math.hypot(se_r, se_c)
        dd = (pick(direct_cy).mean() - pick(direct_rl).mean()) if have_direct else float("nan")
        errs = ""
        for n in counts:
            rl = next(r for r in timed if r["samples"] == n and r["tool"] == "raylit")["stats"][name]["rms_rel"]
            cy = next(r for r in timed if r["samples"] == n and r["tool"] == "cycles")["stats"][name]["rms_rel"]
            errs += f" {100 * rl:.1f} / {100 * cy:.1f} % |"
        L.append(f"| {name} | {texels} | {mr:.4f} | {mc:.4f} | {mc - mr:+.4f} ({100 * (mc - mr) / mr:+.2f} %) | "
                 + (f"{se:.4f} ({(mc - mr) / se:+.1f} σ)" if se > 0 else "—") + f" | {dd:+.4f} |" + errs)
    L.append("")
    text = "\n".join(L)
    with open(os.path.join(a.out, "summary.md"), "w") as f:
        f.write(text)
    print(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--scene", default=os.path.join(REPO, "assets/cornell/cornell_box.gltf"))
    ap.add_argument("--raylit", default=os.path.join(REPO, "target/release/raylit"))
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--samples", default="16,64,256,1024")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--first-round", type=int, default=0, help="number of the first timed round (more rounds into the same OUT)")
    ap.add_argument("--reference", type=int, default=4096)
    ap.add_argument("--cycles-reference", type=int, default=0, help="also a Cycles bake at this many samples")
    ap.add_argument("--bounces", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--parts", default="reference,checks,timed,cycles-reference",
                    help="which runs to do (a later call with other parts appends to the same OUT)")
    ap.add_argument("--summary", action="store_true", help="only write OUT/summary.md from the runs already in OUT")
    a = ap.parse_args()
    if a.summary:
        return summarize(a)
    os.makedirs(os.path.join(a.out, "maps"), exist_ok=True)
    log = open(os.path.join(a.out, "runs.jsonl"), "a")
    cmp = Compare(texel_masks(a.scene, a.resolution))
    maps = lambda name: os.path.join(a.out, "maps", name)

    def record(r, ref=None, kind="timed", **extra):
        r.update(kind=kind, stats=cmp.stats(r["dir"], ref), loadavg=open("/proc/loadavg").read().split()[:3], **extra)
        log.write(json.dumps(r) + "\n")
        log.flush()
        s = r["stats"]["all"]
        print(f"{kind:>10} {r['tool']:>6} B={r['bounces']} N={r['samples']:>5} wall {r['wall_s']:7.2f} s"
              f" cpu {r['cpu_s']:7.2f} s {('bake %.2f s' % r['bake_s']) if 'bake_s' in r else ''}"
              f" mean {s['mean']:.4f} err {100 * s.get('rms_rel', float('nan')):.2f} %", flush=True)
        return r

    parts = set(a.parts.split(","))
    ref_dir = maps(f"raylit_B{a.bounces}_N{a.reference}")
    if "reference" in parts:
        record(raylit(a, ref_dir, a.bounces, a.reference), kind="reference")

    if "checks" in parts:
        rd, cd = maps("raylit_B0"), maps("cycles_B0_N1")
        record(raylit(a, rd, 0, 0), kind="check")
        record(cycles(a, cd, 0, 1), rd, kind="check", against="raylit_B0")
        rd8, cd256 = maps("raylit_B0_ss8"), maps("cycles_B0_N256")
        record(raylit(a, rd8, 0, 0, supersample=8), rd, kind="check", against="raylit_B0")
        record(cycles(a, cd256, 0, 256), rd8, kind="check", against="raylit_B0_ss8")
        for b in (1, 2):
            if b == a.bounces:
                continue
            record(raylit(a, maps(f"raylit_B{b}_N256"), b, 256), kind="check")
            record(cycles(a, maps(f"cycles_B{b}_N256"), b, 256), maps(f"raylit_B{b}_N256"), kind="check",
                   against=f"raylit_B{b}_N256")

    counts = [int(s) for s in a.samples.split(",")]
    for rnd in range(a.first_round, a.first_round + a.rounds if "timed" in parts else 0):
        for n in counts:
            if rnd > a.first_round and n > 256:
                continue
            pair = [("raylit", lambda d: raylit(a, d, a.bounces, n)), ("cycles", lambda d: cycles(a, d, a.bounces, n))]
            if (rnd + counts.index(n)) % 2:
                pair.reverse()
            for tool, f in pair:
                record(f(maps(f"{tool}_B{a.bounces}_N{n}_r{rnd}")), ref_dir, round=rnd)
    if a.cycles_reference and "cycles-reference" in parts:
        record(cycles(a, maps(f"cycles_B{a.bounces}_N{a.cycles_reference}"), a.bounces, a.cycles_reference),
               ref_dir, kind="reference")
    log.close()
    summarize(a)


if __name__ == "__main__":
    main()
