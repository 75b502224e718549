#!/usr/bin/env python3
"""Writes the very large inputs of docs/reliability.md ("Very large inputs"), to rerun its checks.

  tools/make_large_inputs.py mesh OUT.ply [--triangles 5000000]
      a closed UV sphere of radius 50 mm as a binary PLY (x, y, z; triangle faces)
  tools/make_large_inputs.py poses OUT.json [--count 100000] [--width 64 --height 48]
      POSES.json for `posefree render`: random poses about 400 mm in front of the camera
  tools/make_large_inputs.py upscale SRC DST [--factor 6]
      a BOP dataset's images (rgb bilinear, masks and depth nearest) and intrinsics scaled by an
      integer factor, e.g. a `posefree synth --width 640 --height 360` dataset to 3840x2160

Needs numpy (mesh, poses) and Pillow (upscale): Debian's python3-numpy and python3-pil, which
tools/setup.sh installs.
"""
import argparse
import json
import math
import os
import shutil


def write_sphere(path, triangles):
    import numpy as np
    # rings x segments quads of two triangles each; the poles' quads are degenerate slivers.
    rings = max(2, int(round(math.sqrt(triangles / 3.2))))
    segments = max(3, int(round(triangles / (2 * rings))))
    theta = np.linspace(0, math.pi, rings + 1)
    phi = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    vertices = np.stack([50 * np.sin(t) * np.cos(p), 50 * np.sin(t) * np.sin(p), 50 * np.cos(t)],
                        -1).reshape(-1, 3).astype("<f4")
    i = np.arange(rings)[:, None] * segments
    j = np.arange(segments)[None, :]
    a, b = i + j, i + (j + 1) % segments
    c, d = a + segments, b + segments
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                            np.stack([b, c, d], -1).reshape(-1, 3)]).astype("<i4")
    rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rows["n"], rows["i"] = 3, faces
    with open(path, "wb") as f:
        f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
                 "property float x\nproperty float y\nproperty float z\n"
                 f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode())
        f.write(vertices.tobytes())
        f.write(rows.tobytes())
    print(f"{path}: {len(vertices)} vertices, {len(faces)} triangles")


def write_poses(path, count, width, height):
    import numpy as np
    rng = np.random.default_rng(0)
    hypotheses = []
    for _ in range(count):
        axis_angle = rng.normal(0, 0.3, 3)
        angle = np.linalg.norm(axis_angle)
        k = axis_angle / angle
        cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        r = np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross
        t = np.array([0, 0, 400.0]) + rng.normal(0, 10, 3)
        hypotheses.append({"cam_R_m2c": [round(x, 9) for x in r.reshape(-1)],
                           "cam_t_m2c": [round(x, 4) for x in t]})
    f = 1.25 * width
    with open(path, "w") as out:
        json.dump({"cam_K": [f, 0, width / 2, 0, f, height / 2, 0, 0, 1], "width": width,
                   "height": height,
                   "target": {"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 400]},
                   "hypotheses": hypotheses}, out)
    print(f"{path}: {count} hypotheses at {width}x{height}")


def upscale_dataset(src, dst, factor):
    from PIL import Image
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    camera_path = os.path.join(dst, "camera.json")
    camera = json.load(open(camera_path))
    for key in ("width", "height", "fx", "fy", "cx", "cy"):
        camera[key] *= factor
    json.dump(camera, open(camera_path, "w"))
    for split in ("train", "test", "val"):
        root = os.path.join(dst, split)
        if not os.path.isdir(root):
            continue
        for scene in sorted(os.listdir(root)):
            folder = os.path.join(root, scene)
            cameras = json.load(open(os.path.join(folder, "scene_camera.json")))
            for entry in cameras.values():
                k = entry["cam_K"]
                entry["cam_K"] = [k[0] * factor, 0, k[2] * factor, 0, k[4] * factor, k[5] * factor, 0, 0, 1]
            json.dump(cameras, open(os.path.join(folder, "scene_camera.json"), "w"))
            info_path = os.path.join(folder, "scene_gt_info.json")
            if os.path.exists(info_path):
                info = json.load(open(info_path))
                for instances in info.values():
                    for e in instances:
                        for key in ("bbox_obj", "bbox_visib"):
                            e[key] = [x * factor for x in e[key]]
                        for key in ("px_count_all", "px_count_valid", "px_count_visib"):
                            if key in e:
                                e[key] *= factor * factor
                json.dump(info, open(info_path, "w"))
            for sub in sorted(os.listdir(folder)):
                images = os.path.join(folder, sub)
                if not os.path.isdir(images):
                    continue
                resample = Image.BILINEAR if sub in ("rgb", "gray") else Image.NEAREST
                for name in sorted(os.listdir(images)):
                    image = Image.open(os.path.join(images, name))
                    image.resize((image.width * factor, image.height * factor), resample).save(
                        os.path.join(images, name))
    print(f"{dst}: {camera['width']}x{camera['height']}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    mesh = sub.add_parser("mesh")
    mesh.add_argument("out")
    mesh.add_argument("--triangles", type=int, default=5_000_000)
    poses = sub.add_parser("poses")
    poses.add_argument("out")
    poses.add_argument("--count", type=int, default=100_000)
    poses.add_argument("--width", type=int, default=64)
    poses.add_argument("--height", type=int, default=48)
    up = sub.add_parser("upscale")
    up.add_argument("src")
    up.add_argument("dst")
    up.add_argument("--factor", type=int, default=6)
    args = parser.parse_args()
    if args.what == "mesh":
        write_sphere(args.out, args.triangles)
    elif args.what == "poses":
        write_poses(args.out, args.count, args.width, args.height)
    else:
        upscale_dataset(args.src, args.dst, args.factor)


if __name__ == "__main__":
    main()
