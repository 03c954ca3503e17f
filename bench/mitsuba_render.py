#!/usr/bin/env python3
"""Renders one of our glTF scenes (what gltf_scene.py reads: cornell-box, caustic-sphere, the
other diffuse and glass scenes, examples/make_mesh.rs's meshes) with Mitsuba 3 (llvm_ad_rgb) and
times it warm, for the throughput comparisons of ../shared/PEERS.md. Mitsuba shades with face
normals here.

    pip install mitsuba   # 3.9; and, on Debian 12: apt install libllvm19
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        bench/mitsuba_render.py SCENE SIZE SPP [MAX_DEPTH] [OUT.exr]
"""
import os, sys, tempfile, time
import drjit as dr
import mitsuba as mi
from gltf_scene import load

mi.set_variant("llvm_ad_rgb")
path, size, spp = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
depth = int(sys.argv[4]) if len(sys.argv) > 4 else 64
out = sys.argv[5] if len(sys.argv) > 5 else None

meshes, view = load(path)
tmp = tempfile.mkdtemp()
scene = {"type": "scene"}
for m in meshes:
    obj = os.path.join(tmp, m["name"] + ".obj")
    with open(obj, "w") as f:
        f.writelines("v %r %r %r\n" % tuple(p) for p in m["positions"])
        f.writelines("f %d %d %d\n" % (a + 1, b + 1, c + 1) for a, b, c in m["triangles"])
    kind = m["material"]
    if kind["kind"] == "glass":
        bsdf = {"type": "dielectric", "int_ior": kind["ior"], "ext_ior": 1.0}
    else:
        bsdf = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": kind["color"]}}}
    shape = {"type": "obj", "filename": obj, "face_normals": True, "bsdf": bsdf}
    if "radiance" in kind:
        shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": kind["radiance"]}}
    scene[m["name"]] = shape
eye, forward = view["eye"], view["forward"]
scene["sensor"] = {
    "type": "perspective", "fov_axis": "y", "fov": view["yfov_degrees"],
    "to_world": mi.ScalarTransform4f().look_at(origin=eye, target=[e + f for e, f in zip(eye, forward)], up=view["up"]),
    "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
    "sampler": {"type": "independent", "sample_count": spp},
}
# Russian roulette from 5 segments on, as vkmlt's default --rr-depth.
scene["integrator"] = {"type": "path", "max_depth": depth, "rr_depth": 5}
loaded = mi.load_dict(scene)
mi.render(loaded, spp=1)  # the first render compiles its kernels
start = time.time()
image = mi.render(loaded, spp=spp)
dr.eval(image)
dr.sync_thread()  # evaluation is asynchronous
seconds = time.time() - start
if out:
    mi.util.write_bitmap(out, image)
print(f"mitsuba {spp} spp at {size}x{size} in {seconds:.2f} s: {spp * size * size / seconds / 1e3:.1f}k samples/s")
