"""Reads the glTF scenes the peer scripts (mitsuba_render.py, luxcore_render.py) can render: .gltf
with data-URI buffers or .glb, meshes on untransformed nodes, and one camera node with a matrix.
Materials: Lambertian base colors, smooth glass (KHR_materials_transmission with
KHR_materials_ior) and emissive materials (one-sided area lights). Anything else is refused.
"""
import base64, json, math, struct, sys


SUPPORTED_EXTENSIONS = {"KHR_materials_specular", "KHR_materials_emissive_strength", "KHR_materials_transmission",
                        "KHR_materials_ior"}


def load(path):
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

    unsupported = set(g.get("extensionsUsed", [])) - SUPPORTED_EXTENSIONS
    if unsupported:
        sys.exit(f"{path}: uses {', '.join(sorted(unsupported))}, which these scripts do not translate")
    meshes = []
    for k, node in enumerate(g["nodes"]):
        if "mesh" not in node:
            continue
        if any(key in node for key in ("matrix", "translation", "rotation", "scale")):
            sys.exit(f"{path}: node {k} has a transform, which this script does not apply")
        for j, prim in enumerate(g["meshes"][node["mesh"]]["primitives"]):
            p, idx = accessor(prim["attributes"]["POSITION"]), accessor(prim["indices"])
            meshes.append({
                "name": f"mesh{k}_{j}",
                "positions": [p[i:i + 3] for i in range(0, len(p), 3)],
                "triangles": [idx[i:i + 3] for i in range(0, len(idx), 3)],
                "material": material(path, g["materials"][prim["material"]]),
            })
    camera = next(n for n in g["nodes"] if "camera" in n)
    M = camera["matrix"]  # column-major: the view looks along -Z
    view = {"eye": M[12:15], "forward": [-M[8], -M[9], -M[10]], "up": M[4:7],
            "yfov_degrees": math.degrees(g["cameras"][camera["camera"]]["perspective"]["yfov"])}
    return meshes, view


def material(path, m):
    """{"kind": "diffuse" or "glass", "color": base color, "ior": glass only, "radiance": emitters only}."""
    ext = m.get("extensions", {})
    pbr = m.get("pbrMetallicRoughness", {})
    if "baseColorTexture" in pbr or "normalTexture" in m or "emissiveTexture" in m:
        sys.exit(f"{path}: material '{m.get('name')}': textures are not supported")
    out = {"kind": "diffuse", "color": pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]}
    if ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0) > 0:
        if pbr.get("roughnessFactor", 1.0) != 0 or "KHR_materials_volume" in ext:
            sys.exit(f"{path}: material '{m.get('name')}': only smooth, clear glass is supported")
        out = {"kind": "glass", "ior": ext.get("KHR_materials_ior", {}).get("ior", 1.5)}
    elif pbr.get("metallicFactor", 1.0) != 0:
        sys.exit(f"{path}: material '{m.get('name')}': metals are not supported")
    elif ext.get("KHR_materials_specular", {}).get("specularFactor", 1.0) != 0:
        # vkmlt gives such a material a glossy dielectric layer; only specularFactor 0 is Lambertian.
        sys.exit(f"{path}: material '{m.get('name')}': only Lambertian (specularFactor 0) diffuse is supported")
    if any(m.get("emissiveFactor", [0])):
        strength = ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
        out["radiance"] = [c * strength for c in m["emissiveFactor"]]
    return out
