#!/usr/bin/env python3
"""Refines the poses of a BOP results file with posefree's search refiner, against each object's
visible mask (the dataset's mask_visib files, standing in for a segmentation), and writes the
refined poses as a BOP results file (score: the final mask IoU).

    PYTHONPATH=build/python /usr/bin/python3 examples/refine_results.py DATASET RESULTS.csv OUT.csv

Each estimate is matched to the annotation of its (scene_id, im_id, obj_id) with the nearest
ground-truth translation; estimates of objects or images the dataset does not hold are skipped.
"""

import argparse
import time

import numpy as np

import posefree


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", help="BOP dataset folder")
    parser.add_argument("results", help="BOP results CSV to refine")
    parser.add_argument("out", help="refined BOP results CSV to write")
    parser.add_argument("--split", default="test")
    parser.add_argument("--steps", type=int, default=30, help="search steps per pose (default 30)")
    args = parser.parse_args()

    data = posefree.Dataset(args.dataset, split=args.split)
    ann = data.annotations()
    est = posefree.read_results(args.results)
    objects = sorted(data.objects)
    refiner = posefree.SearchRefiner([data.objects[o]["model"] for o in objects])

    keep, targets, cameras = [], [], []
    for i in range(len(est["obj_id"])):
        same = np.flatnonzero((ann["scene_id"] == est["scene_id"][i]) & (ann["im_id"] == est["im_id"][i]) &
                              (ann["obj_id"] == est["obj_id"][i]))
        if len(same) == 0 or not ann["mask_visib"][same[0]]:
            continue
        j = same[np.argmin(np.linalg.norm(ann["t"][same] - est["t"][i], axis=1))]
        keep.append(i)
        targets.append(posefree.read_image(ann["mask_visib"][j], channels=1))
        cameras.append(data.camera(int(ann["scene_id"][j]), int(ann["im_id"][j])))
    if not keep:
        raise SystemExit(f"no estimate of {args.results} matches an annotation with a mask_visib file of {args.dataset}")
    keep = np.array(keep)
    mesh = np.array([objects.index(o) for o in est["obj_id"][keep]])

    start = time.perf_counter()
    out = refiner.refine(mesh, np.stack(cameras), targets, est["R"][keep], est["t"][keep], steps=args.steps)
    seconds = time.perf_counter() - start

    refined = {key: est[key][keep] for key in ("scene_id", "im_id", "obj_id")}
    refined.update(R=out["R"], t=out["t"], score=out["iou"], time=np.full(len(keep), seconds / len(keep)))
    posefree.write_results(args.out, refined)
    print(f"{len(keep)} of {len(est['obj_id'])} estimates refined in {seconds:.1f} s "
          f"({out['renders'].mean():.0f} renders each): mask IoU {out['iou_initial'].mean():.3f} -> "
          f"{out['iou'].mean():.3f}; wrote {args.out}")


if __name__ == "__main__":
    main()
