#!/usr/bin/env python3
"""Renders one of our glTF scenes (what gltf_scene.py reads) with LuxCore 2.11 for the equal-time
comparisons of ../shared/PEERS.md, and writes the image as OpenEXR.

    pip install pyluxcore   # 2.11
    bench/luxcore_render.py SCENE SIZE SECONDS MAX_DEPTH ENGINE SAMPLER OUT.exr [SEED]

ENGINE: PATHCPU or BIDIRCPU; SAMPLER: METROPOLIS, SOBOL or RANDOM. LuxCore's own defaults
otherwise (Russian roulette included; Metropolis' large-step rate 0.4). BIDIRCPU limits its
camera and light subpaths to MAX_DEPTH each, not their sum (it has no such limit). SECONDS is
LuxCore's halt time, which starts after its scene preprocessing.
"""
import os, sys, time
import pyluxcore
from gltf_scene import load

path, size, seconds, depth, engine, sampler, out = sys.argv[1:8]
seed = int(sys.argv[8]) if len(sys.argv) > 8 else 131  # LuxCore's default
size, seconds, depth = int(size), float(seconds), int(depth)
meshes, view = load(path)

pyluxcore.Init()


def properties(pairs):
    props = pyluxcore.Properties()
    for key, value in pairs:
        props.Set(pyluxcore.Property(key, value))
    return props


scene = pyluxcore.Scene()
pairs = []
for m in meshes:
    scene.DefineMesh(m["name"], [tuple(p) for p in m["positions"]], [tuple(t) for t in m["triangles"]],
                     None, None, None, None)
    mat = f"scene.materials.{m['name']}"
    kind = m["material"]
    if kind["kind"] == "glass":
        pairs += [(f"{mat}.type", "glass"), (f"{mat}.kr", [1.0] * 3), (f"{mat}.kt", [1.0] * 3),
                  (f"{mat}.interiorior", kind["ior"]), (f"{mat}.exteriorior", 1.0)]
    else:
        pairs += [(f"{mat}.type", "matte"), (f"{mat}.kd", [0.0] * 3 if "radiance" in kind else list(kind["color"]))]
    if "radiance" in kind:
        # The radiance as given: gain 1, no power or efficiency normalization.
        pairs += [(f"{mat}.emission", list(kind["radiance"])), (f"{mat}.emission.gain", [1.0] * 3),
                  (f"{mat}.emission.power", 0.0), (f"{mat}.emission.efficency", 0.0)]
    pairs += [(f"scene.objects.{m['name']}.shape", m["name"]), (f"scene.objects.{m['name']}.material", m["name"])]
eye, forward = view["eye"], view["forward"]
pairs += [
    ("scene.camera.type", "perspective"), ("scene.camera.lookat.orig", list(eye)),
    ("scene.camera.lookat.target", [e + f for e, f in zip(eye, forward)]), ("scene.camera.up", list(view["up"])),
    ("scene.camera.fieldofview", view["yfov_degrees"]),
    # LuxCore 2.11 maps film y with one row of shift against a centred pinhole (PEERS.md); in the
    # image SaveOutputs writes (rows from the top) the window moves down a row to undo it.
    # Checked on cornell-box: with it a PATHCPU render is within noise of ours; without it the
    # light's edge row differs.
    ("scene.camera.screenwindow", [-1.0, 1.0, -1.0 - 2.0 / size, 1.0 - 2.0 / size]),
]
scene.Parse(properties(pairs))

config = properties([
    ("renderengine.type", engine), ("renderengine.seed", seed), ("sampler.type", sampler), ("native.threads.count", 2),
    ("film.width", size), ("film.height", size), ("film.filter.type", "NONE"),
    ("path.pathdepth.total", depth), ("path.pathdepth.diffuse", depth), ("path.pathdepth.glossy", depth),
    ("path.pathdepth.specular", depth), ("path.maxdepth", depth), ("light.maxdepth", depth),
    ("batch.halttime", seconds), ("film.outputs.0.type", "RGB"), ("film.outputs.0.filename", os.path.abspath(out)),
])
session = pyluxcore.RenderSession(pyluxcore.RenderConfig(config, scene))
start = time.time()
session.Start()
while not session.HasDone():
    time.sleep(0.2)
    session.UpdateStats()
session.Stop()
stats = session.GetStats()
session.GetFilm().SaveOutputs()
samples = stats.Get("stats.renderengine.total.samplecount").GetFloat()
elapsed = time.time() - start
print(f"luxcore {engine} + {sampler}: {samples / size / size:.1f} samples per pixel at {size}x{size} "
      f"in {elapsed:.1f} s ({samples / elapsed / 1e3:.1f}k samples/s)")
