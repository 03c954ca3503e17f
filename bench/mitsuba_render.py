#!/usr/bin/env python3
"""Renders one of our glTF scenes with Mitsuba 3 (llvm_ad_rgb) and times it warm, for the
throughput comparisons of ../shared/PEERS.md. Covers what scenes/cornell-box.gltf and
examples/make_mesh.rs use: .gltf with data-URI buffers or .glb, meshes on untransformed nodes,
Lambertian base colors, emissive materials as one-sided area lights, a camera node with a matrix.
Anything else is refused. Mitsuba shades with face normals here.

    pip install mitsuba   # 3.9; and, on Debian 12: apt install libllvm19
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        bench/mitsuba_render.py SCENE SIZE SPP [MAX_DEPTH] [OUT.exr]
"""
import base64, json, math, os, struct, sys, tempfile, time
import drjit as dr
import mitsuba as mi

mi.set_variant("llvm_ad_rgb")
path, size, spp = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
depth = int(sys.argv[4]) if len(sys.argv) > 4 else 64
out = sys.argv[5] if len(sys.argv) > 5 else None

raw = open(path, "rb").read()
if raw[:4] == b"glTF":
    json_len = struct.unpack_from("<I", raw, 12)[0]
    g = json.loads(raw[20:20 + json_len])
    data = raw[20 + json_len + 8:]
else:
    g = json.loads(raw)
    data = base64.b64decode(g["buffers"][0]["uri"].split(",", 1)[1])


def accessor(i):
    a = g["accessors"][i]
    v = g["bufferViews"][a["bufferView"]]
    if v.get("byteStride", 0) not in (0, 12):
        sys.exit(f"{path}: interleaved buffer views are not supported")
    n = {"VEC3": 3, "SCALAR": 1}[a["type"]] * a["count"]
    fmt = {5126: "f", 5125: "I", 5123: "H"}[a["componentType"]]
    return struct.unpack_from(f"<{n}{fmt}", data, v.get("byteOffset", 0) + a.get("byteOffset", 0))


tmp = tempfile.mkdtemp()
scene = {"type": "scene"}
for k, node in enumerate(g["nodes"]):
    if "mesh" not in node:
        continue
    if any(key in node for key in ("matrix", "translation", "rotation", "scale")):
        sys.exit(f"{path}: node {k} has a transform, which this script does not apply")
    for j, prim in enumerate(g["meshes"][node["mesh"]]["primitives"]):
        p, idx = accessor(prim["attributes"]["POSITION"]), accessor(prim["indices"])
        obj = os.path.join(tmp, f"mesh{k}_{j}.obj")
        with open(obj, "w") as f:
            f.writelines("v %r %r %r\n" % p[i:i + 3] for i in range(0, len(p), 3))
            f.writelines("f %d %d %d\n" % (idx[i] + 1, idx[i + 1] + 1, idx[i + 2] + 1) for i in range(0, len(idx), 3))
        m = g["materials"][prim["material"]]
        color = m["pbrMetallicRoughness"]["baseColorFactor"][:3]
        shape = {"type": "obj", "filename": obj, "face_normals": True,
                 "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": color}}}}
        if any(m.get("emissiveFactor", [0])):
            strength = m.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [c * strength for c in m["emissiveFactor"]]}}
        scene[f"shape{k}_{j}"] = shape
camera = next(n for n in g["nodes"] if "camera" in n)
M = camera["matrix"]  # column-major: the view looks along -Z
eye, forward, up = M[12:15], [-M[8], -M[9], -M[10]], M[4:7]
yfov = math.degrees(g["cameras"][camera["camera"]]["perspective"]["yfov"])
scene["sensor"] = {
    "type": "perspective", "fov_axis": "y", "fov": yfov,
    "to_world": mi.ScalarTransform4f().look_at(origin=eye, target=[e + f for e, f in zip(eye, forward)], up=up),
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
