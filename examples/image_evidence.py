#!/usr/bin/env python3
"""How well does 2D evidence tell a pose estimator's start from the ground truth?

For each annotated instance with a start (the highest-scored row of its image and object in a BOP
results CSV) and a detection mask of its class, renders the ground truth, the start and the ground
truth moved a little (rotated, pushed in depth, shifted in the image), and scores each against the
image by three measures:

  edges     the image's colour gradient across the rendered outline (its component along the
            outline's normal), averaged over the outline where the detection says the object is seen
  visible   the refiner's visible-part score (docs/refining_your_data.md): (|R & T| - 0.1 |R \\ (T | I)|) / |T|,
            T the detection's mask, I the other detections and a band of 3 px around T (the
            refiner's band is 4 % of the mask's box: 2-6 px on these objects)
  iou       the IoU of the rendered silhouette with the detection's mask

and prints, per comparison, the share of instances where the ground truth scores higher. An
instance's detection is the one of its class that overlaps the start's silhouette most. A share
near 50 % means the measure cannot tell the two poses apart; below 50 %, it prefers the other.

    PYTHONPATH=build/python /usr/bin/python3 examples/image_evidence.py DATASET RESULTS.csv DETECTIONS.json \\
        [--max-image-id 549] [--min-visib 0.3]

DETECTIONS.json: BOP/COCO detections with masks as uncompressed COCO RLE (the `counts` list).
"""

import argparse
import json
from collections import defaultdict

import numpy as np

import posefree


def decode_rle(segmentation):
    h, w = segmentation["size"]
    counts = segmentation["counts"]
    if isinstance(counts, str):
        raise SystemExit("image_evidence: compressed RLE strings are not read here; give the counts as a list")
    flat = np.zeros(h * w, bool)
    ends = np.cumsum(counts)
    for start, end in zip(ends[0::2], ends[1::2]):  # runs alternate 0 and 1, starting with 0
        flat[start:end] = True
    return flat.reshape(w, h).T  # column-major


def shifted(a, dy, dx):
    out = np.zeros_like(a)
    h, w = a.shape
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = a[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
    return out


def dilated(mask, radius):
    out = mask.copy()
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            if dy * dy + dx * dx <= radius * radius:
                out |= shifted(mask, dy, dx)
    return out


def outline(mask):  # pixels inside with a 4-neighbour outside
    inner = mask & shifted(mask, 1, 0) & shifted(mask, -1, 0) & shifted(mask, 0, 1) & shifted(mask, 0, -1)
    return mask & ~inner


def smoothed(a):  # binomial 5-tap, both axes
    for axis in (0, 1):
        a = sum(w * np.roll(a, k - 2, axis) for k, w in enumerate((1, 4, 6, 4, 1))) / 16
    return a


def gradient(a):  # central differences of a smoothed image
    a = smoothed(a)
    return np.roll(a, -1, 1) - np.roll(a, 1, 1), np.roll(a, -1, 0) - np.roll(a, 1, 0)


def colour_gradient(rgb):  # per pixel, the gradient of the channel that changes most
    best = None
    for c in range(3):
        gx, gy = gradient(rgb[..., c].astype(np.float32))
        magnitude = np.hypot(gx, gy)
        if best is None:
            best = [magnitude, gx, gy]
        else:
            take = magnitude > best[0]
            for k, v in enumerate((magnitude, gx, gy)):
                best[k] = np.where(take, v, best[k])
    return best[1], best[2]


def scores(mask, target, hidden, seen, image_gradient):
    nx, ny = gradient(mask.astype(np.float32))
    norm = np.hypot(nx, ny) + 1e-6
    across = np.abs(image_gradient[0] * nx + image_gradient[1] * ny) / norm
    line = outline(mask) & seen
    return {
        "edges": across[line].sum() / max(line.sum(), 1),
        "visible": ((mask & target).sum() - 0.1 * (mask & ~(target | hidden)).sum()) / target.sum(),
        "iou": (mask & target).sum() / max((mask | target).sum(), 1),
    }


def rotation(axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.radians(degrees)
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", help="BOP dataset folder with ground truth")
    parser.add_argument("results", help="BOP results CSV: the starts")
    parser.add_argument("detections", help="BOP/COCO detections JSON with masks")
    parser.add_argument("--split", default="test")
    parser.add_argument("--max-image-id", type=int, default=None, help="only images with a smaller id")
    parser.add_argument("--min-visib", type=float, default=0.3, help="only instances at least this visible")
    parser.add_argument("--min-score", type=float, default=0.5, help="detections below this score are ignored")
    parser.add_argument("--seed", type=int, default=0, help="of the perturbations' directions")
    args = parser.parse_args()

    data = posefree.Dataset(args.dataset, split=args.split, min_visib=args.min_visib)
    ann = data.annotations()
    est = posefree.read_results(args.results)
    starts = {}
    for i in np.argsort(est["score"]):  # the highest-scored row of each image and object last
        starts[(est["scene_id"][i], est["im_id"][i], est["obj_id"][i])] = (est["R"][i], est["t"][i])
    detections = defaultdict(list)
    for d in json.load(open(args.detections)):
        if d["score"] >= args.min_score and "segmentation" in d and sum(d["segmentation"]["counts"][1::2]) > 0:
            detections[(d["scene_id"], d["image_id"])].append(d)

    rng = np.random.default_rng(args.seed)
    renderers, gradients, masks = {}, {}, {}
    moves = {"the start": None, "rotated 2 deg": ("rotate", 2), "rotated 5 deg": ("rotate", 5),
             "depth 1.5 %": ("depth", 1.5), "depth 3 %": ("depth", 3), "shifted 1 px": ("shift", 1),
             "shifted 2 px": ("shift", 2)}
    wins = {name: defaultdict(list) for name in moves}
    for i in range(len(ann["obj_id"])):
        scene, im, obj = int(ann["scene_id"][i]), int(ann["im_id"][i]), int(ann["obj_id"][i])
        if (args.max_image_id is not None and im >= args.max_image_id) or (scene, im, obj) not in starts:
            continue
        image_detections = detections.get((scene, im), [])
        if not any(d["category_id"] == obj for d in image_detections):
            continue
        K = data.camera(scene, im)
        R_gt, t_gt = ann["R"][i], ann["t"][i]
        poses = [(R_gt, t_gt)]
        for move in moves.values():
            if move is None:
                poses.append(starts[(scene, im, obj)])
            elif move[0] == "rotate":
                poses.append((rotation(rng.normal(size=3), move[1]) @ R_gt, t_gt))
            elif move[0] == "depth":
                poses.append((R_gt, t_gt * (1 + rng.choice([-1, 1]) * move[1] / 100)))
            else:
                d = rng.normal(size=2)
                d *= move[1] / np.linalg.norm(d)
                poses.append((R_gt, t_gt + np.array([d[0] * t_gt[2] / K[0, 0], d[1] * t_gt[2] / K[1, 1], 0])))
        if (scene, im) not in gradients:
            rgb = posefree.read_image(data.image_path(scene, im), 3)
            gradients[(scene, im)] = colour_gradient(rgb)
            masks[(scene, im)] = [(d["category_id"], decode_rle(d["segmentation"])) for d in image_detections]
        height, width = gradients[(scene, im)][0].shape
        if obj not in renderers:
            renderers[obj] = posefree.Renderer(data.objects[obj]["model"], width, height, lod="none")
        rendered = renderers[obj].render(np.stack([p[0] for p in poses]), np.stack([p[1] for p in poses]), K,
                                         ["mask"])["mask"] > 0
        # The instance's detection: of its class, overlapping the start's silhouette most.
        own = max((m for c, m in masks[(scene, im)] if c == obj), key=lambda m: (m & rendered[1]).sum())
        band = dilated(own, 3)
        hidden = band & ~own
        for _, m in masks[(scene, im)]:
            if m is not own:
                hidden |= m & ~own
        seen = dilated(own, 4) & ~(hidden & ~band)
        s = [scores(m, own, hidden, seen, gradients[(scene, im)]) for m in rendered]
        for k, name in enumerate(moves, start=1):
            for measure in s[0]:
                wins[name][measure].append(s[0][measure] > s[k][measure])

    n = len(wins["the start"]["iou"])
    print(f"{n} instances; the share where the ground truth scores higher than")
    print(f"{'':16s}" + "".join(f"{m:>10s}" for m in ("edges", "visible", "iou")))
    for name, by_measure in wins.items():
        print(f"{name:16s}" + "".join(f"{100 * np.mean(by_measure[m]):9.1f}%" for m in ("edges", "visible", "iou")))


if __name__ == "__main__":
    main()
