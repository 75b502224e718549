#!/usr/bin/env python3
"""What the Python binding costs: environment steps per second of a random-action loop over
posefree.VectorEnv beside `posefree bench env`'s C++ loop, same dataset, batch size and settings,
in one run (docs/python.md). Prints both and their ratio; writes OUT/bench_python.json.

    PYTHONPATH=build/python /usr/bin/python3 tools/bench_python.py [--envs 256] [--steps 30]
"""

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

import posefree


def python_rate(dataset, envs, steps, warmup):
    env = posefree.VectorEnv(str(dataset), None, num_envs=envs, seed=0, split="train", min_visib=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(warmup):
        env.step(rng.integers(0, 13, (envs, 2)))
    start = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(0, 13, (envs, 2)))  # actions, step, rewards, flags and info, as a trainer takes them
    return envs * steps / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--binary", default="build/tools/posefree", help="the posefree executable")
    parser.add_argument("--envs", type=int, default=256, help="batch size B (default 256)")
    parser.add_argument("--steps", type=int, default=30, help="timed steps of each loop (default 30)")
    parser.add_argument("--rounds", type=int, default=2, help="C++ / Python pairs, alternated (default 2)")
    parser.add_argument("--out", default="out/bench_python", help="output folder")
    args = parser.parse_args()
    out = Path(args.out)
    rows = []
    for round_ in range(args.rounds):
        subprocess.run([args.binary, "bench", "env", "--envs", str(args.envs), "--steps", str(args.steps),
                        "--out", str(out)], check=True, capture_output=True)
        cpp = json.load(open(out / "bench_env.json"))["rows"][0]["env_steps_per_s"]
        py = python_rate(out / "dataset", args.envs, args.steps, warmup=3)
        rows.append({"round": round_ + 1, "cpp_env_steps_per_s": cpp, "python_env_steps_per_s": py, "ratio": py / cpp})
        print(f"round {round_ + 1}: C++ {cpp:8.0f} env steps/s   Python {py:8.0f} env steps/s   "
              f"Python / C++ {py / cpp:.3f}")
    ratio = float(np.median([r["ratio"] for r in rows]))
    print(f"median Python / C++: {ratio:.3f} (B = {args.envs}, device {posefree.default_device().name})")
    (out / "bench_python.json").write_text(json.dumps({"envs": args.envs, "steps": args.steps, "rows": rows,
                                                       "median_ratio": ratio}, indent=1) + "\n")


if __name__ == "__main__":
    main()
