#!/usr/bin/env python3
"""Writes the hand-made seed inputs of tests/fuzz/corpus (python3 standard library only).

Each harness starts from small valid files of its format, with the features its parser handles
(binary and ASCII encodings, colours, normals, texture coordinates, node transforms, symmetries,
every training section), so that the fuzzer mutates inputs that reach deep into the parser.
The checkpoint seed is made by posefree itself (tests/fuzz/README.md). Rerun after changing
this script; the files it writes are committed.
"""
import base64
import json
import os
import struct
import zlib

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")

TETRA_V = [(0, 0, 0), (10, 0, 0), (0, 10, 0), (0, 0, 10)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def put(target, name, data):
    os.makedirs(os.path.join(ROOT, target), exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(ROOT, target, name), "wb") as f:
        f.write(data)


def ply_files():
    head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    body = "".join(f"{x} {y} {z}\n" for x, y, z in TETRA_V)
    faces = "".join(f"3 {a} {b} {c}\n" for a, b, c in TETRA_F)
    put("fuzz_mesh_ply", "ascii.ply", head + "element face 4\nproperty list uchar int vertex_indices\nend_header\n" + body + faces)
    # Binary, with colours and normals, a quad face (triangulated by the loader).
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            "element face 2\nproperty list uchar int vertex_indices\nend_header\n").encode()
    verts = b"".join(struct.pack("<6f3B", x, y, z, 0, 0, 1, 200, 100, 50) for x, y, z in TETRA_V)
    faces = struct.pack("<B3i", 3, 0, 1, 2) + struct.pack("<B4i", 4, 0, 1, 3, 2)
    put("fuzz_mesh_ply", "binary_colour_quad.ply", head + verts + faces)
    head = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "property float texture_u\nproperty float texture_v\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n")
    put("fuzz_mesh_ply", "texcoords.ply", head + "0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n")
    # Big-endian, double positions, an element the reader skips, a per-face list that is not
    # the indices, a TextureFile comment and a pentagon.
    head = ("ply\nformat binary_big_endian 1.0\ncomment TextureFile skin.png\nelement vertex 4\n"
            "property double x\nproperty double y\nproperty double z\nproperty ushort red\n"
            "property ushort green\nproperty ushort blue\nproperty float s\nproperty float t\n"
            "element edge 1\nproperty int vertex1\nproperty int vertex2\n"
            "element face 2\nproperty list uchar uint vertex_indices\nproperty list uchar float texcoord\n"
            "end_header\n").encode()
    verts = b"".join(struct.pack(">3d3H2f", x, y, z, 65535, 0, 300, x / 10, y / 10) for x, y, z in TETRA_V)
    edges = struct.pack(">2i", 0, 1)
    faces = struct.pack(">B3IB2f", 3, 0, 2, 1, 2, 0.5, 0.5) + struct.pack(">B5IB", 5, 0, 1, 3, 2, 1, 0)
    put("fuzz_mesh_ply", "big_endian_polygon.ply", head + verts + edges + faces)


def obj_files():
    v = "".join(f"v {x} {y} {z}\n" for x, y, z in TETRA_V)
    f = "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in TETRA_F)
    put("fuzz_mesh_obj", "plain.obj", v + f)
    put("fuzz_mesh_obj", "uv_normals.obj",
        "mtllib missing.mtl\n" + v + "vt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nusemtl m\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/2/1\n")


def stl_files():
    facets = "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in (TETRA_V[a], TETRA_V[b], TETRA_V[c]))
        + "endloop\nendfacet\n" for a, b, c in TETRA_F)
    put("fuzz_mesh_stl", "ascii.stl", "solid tetra\n" + facets + "endsolid tetra\n")
    binary = b"\0" * 80 + struct.pack("<I", len(TETRA_F))
    for a, b, c in TETRA_F:
        binary += struct.pack("<12fH", 0, 0, 0, *TETRA_V[a], *TETRA_V[b], *TETRA_V[c], 0)
    put("fuzz_mesh_stl", "binary.stl", binary)


def gltf_model():
    positions = b"".join(struct.pack("<3f", *p) for p in TETRA_V)
    normals = b"".join(struct.pack("<3f", 0, 0, 1) for _ in TETRA_V)
    uvs = b"".join(struct.pack("<2f", x / 10, y / 10) for x, y, _ in TETRA_V)
    indices = b"".join(struct.pack("<3H", *f) for f in TETRA_F)
    blob = positions + normals + uvs + indices
    views = [(0, len(positions)), (len(positions), len(normals)), (len(positions) + len(normals), len(uvs)),
             (len(positions) + len(normals) + len(uvs), len(indices))]
    model = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"children": [1], "translation": [1, 2, 3]},
                  {"mesh": 0, "rotation": [0, 0, 0.7071068, 0.7071068], "scale": [1, 2, 1]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                                    "indices": 3, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.25, 1]}}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [10, 10, 10]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 12, "type": "SCALAR"},
        ],
    }
    return model, blob


def gltf_files():
    model, blob = gltf_model()
    model["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    put("fuzz_mesh_gltf", "tetra.gltf", json.dumps(model))
    model, blob = gltf_model()
    text = json.dumps(model).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    put("fuzz_mesh_glb", "tetra.glb", struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


def png(width, height, bit_depth, colour_type, rows, palette=None):
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    raw = b"".join(b"\0" + row for row in rows)
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0))
    if palette:
        out += chunk(b"PLTE", palette)
    return out + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def png_files():
    put("fuzz_png", "gray8.png", png(3, 2, 8, 0, [bytes([0, 128, 255])] * 2))
    put("fuzz_png", "rgb8.png", png(2, 2, 8, 2, [bytes([255, 0, 0, 0, 255, 0])] * 2))
    put("fuzz_png", "rgba8.png", png(2, 1, 8, 6, [bytes([1, 2, 3, 4, 5, 6, 7, 8])]))
    put("fuzz_png", "gray_alpha8.png", png(2, 1, 8, 4, [bytes([9, 255, 10, 0])]))
    put("fuzz_png", "gray16.png", png(2, 2, 16, 0, [struct.pack(">2H", 1000, 65535)] * 2))
    put("fuzz_png", "palette.png", png(2, 2, 8, 3, [bytes([0, 1])] * 2, palette=bytes([0, 0, 0, 255, 255, 255])))
    put("fuzz_png", "gray1.png", png(8, 1, 1, 0, [bytes([0b10110010])]))


def poses_files():
    eye = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    poses = {"cam_K": [500, 0, 32, 0, 500, 24, 0, 0, 1], "width": 64, "height": 48,
             "hypotheses": [{"cam_R_m2c": eye, "cam_t_m2c": [0, 0, 500]},
                            {"cam_R_m2c": [0, -1, 0, 1, 0, 0, 0, 0, 1], "cam_t_m2c": [5, -5, 600]}]}
    put("fuzz_poses_json", "hypotheses.json", json.dumps(poses))
    poses["target"] = {"cam_R_m2c": eye, "cam_t_m2c": [0, 0, 510]}
    put("fuzz_poses_json", "with_target.json", json.dumps(poses, indent=1))


def bop_files():
    eye = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    put("fuzz_bop_scene_gt", "one.json", json.dumps({"0": [{"cam_R_m2c": eye, "cam_t_m2c": [0, 0, 500], "obj_id": 1}]}))
    put("fuzz_bop_scene_gt", "two.json", json.dumps({"0": [{"cam_R_m2c": eye, "cam_t_m2c": [0, 0, 500], "obj_id": 1},
                                                           {"cam_R_m2c": [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                                                            "cam_t_m2c": [10.5, -3.25, 700.125], "obj_id": 2}]}))
    put("fuzz_bop_scene_gt_info", "one.json", json.dumps({"0": [{"bbox_obj": [0, 0, 4, 3], "bbox_visib": [1, 1, 2, 2],
                                                                 "px_count_all": 12, "px_count_valid": 12,
                                                                 "px_count_visib": 6, "visib_fract": 0.5}]}))
    put("fuzz_bop_scene_camera", "one.json", json.dumps({"0": {"cam_K": [500, 0, 2, 0, 500, 1.5, 0, 0, 1], "depth_scale": 0.1,
                                                              "cam_R_w2c": eye, "cam_t_w2c": [0, 0, 0]}}))
    put("fuzz_bop_camera", "camera.json", json.dumps({"cx": 2, "cy": 1.5, "depth_scale": 1, "fx": 500, "fy": 500,
                                                      "height": 3, "width": 4}))
    info = {"1": {"diameter": 100, "min_x": -1, "min_y": -2, "min_z": -3, "size_x": 2, "size_y": 4, "size_z": 6}}
    put("fuzz_bop_models_info", "plain.json", json.dumps(info))
    info["1"]["symmetries_discrete"] = [[-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]]
    info["1"]["symmetries_continuous"] = [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]
    put("fuzz_bop_models_info", "symmetries.json", json.dumps(info))


def results_files():
    put("fuzz_results_csv", "results.csv",
        "scene_id,im_id,obj_id,score,R,t,time\n"
        "1,0,1,0.9,1 0 0 0 1 0 0 0 1,0 0 500,0.5\n"
        "1,0,1,-1,0 -1 0 1 0 0 0 0 1,10.5 -3.25 700.125,-1\n")


def config_files():
    put("fuzz_train_config", "empty.toml", "")
    put("fuzz_train_config", "sections.toml", """[env]
num_envs = 4
max_steps = 6
state_width = 32
state_height = 24
target_channel = "mask"
[network]
backbone = "light"
mask_head = true
[ppo]
rollout_steps = 6
batch = 16
epochs = 1
lr = 3e-4
[vtrace]
n_steps = 2
batch = 8
[imitation]
iterations = 2
teacher = "joint"
mask_coef = 0.5
[run]
split = "train"
objects = [1, 5]
iterations = 2
extra_datasets = ["out/synth"]
""")


if __name__ == "__main__":
    ply_files()
    obj_files()
    stl_files()
    gltf_files()
    png_files()
    poses_files()
    bop_files()
    results_files()
    config_files()
