#!/usr/bin/env python3
"""The device check `--invocation-reorder` is waiting for: is it right, and does it pay?

Run it on a machine whose Vulkan device offers VK_NV_ray_tracing_invocation_reorder (an NVIDIA
GPU of the RTX 40 series or later, for one); nothing here needs more than Python 3 and a release
build. It does, in one go:

1. the agreement test, `cargo test --release --test backend invocation_reorder` (every
   integrator's image with reordering against the plain pipeline's, within standard errors);
2. renders of each scene through `--backend pipeline` with and without `--invocation-reorder`,
   interleaved and repeated (`--rounds`, one untimed round first), render time only
   (`render_seconds` of `--stats-json`); per scene the median of the pairwise speed ratios with
   their range, and the ratio of the two fastest runs.

On a device without the extension the first reordered render is refused by name, and this
script says so and exits 1 (docs/benchmarks.md, "Ray reordering").

    python3 xtask/gpu/invocation_reorder_check.py --neelab target/release/neelab \\
        --scenes cornell,glossy,glass,many_lights --size 512 --spp 64 --rounds 6
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def render(neelab, scene, size, spp, reorder, out_dir):
    stats = os.path.join(out_dir, "stats.json")
    args = [neelab, "render", scene, "--width", str(size), "--height", str(size), "--spp", str(spp),
            "--backend", "pipeline", "--output", os.path.join(out_dir, "out.exr"), "--stats-json", stats, "-q"]
    if reorder:
        args.append("--invocation-reorder")
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(args)} failed ({done.returncode}):\n{done.stderr.strip()}")
    with open(stats) as f:
        return json.load(f)["render_seconds"]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--neelab", required=True, help="the release build of neelab")
    p.add_argument("--scenes", default="cornell,glossy,glass,many_lights", help="suite scenes (assets/scenes/NAME)")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--rounds", type=int, default=6)
    p.add_argument("--skip-test", action="store_true", help="only time (the agreement test ran already)")
    a = p.parse_args()
    if not a.skip_test:
        test = subprocess.run(["cargo", "test", "--release", "--test", "backend", "invocation_reorder", "--",
                               "--nocapture"], cwd=ROOT, capture_output=True, text=True)
        print(test.stdout[-2000:], test.stderr[-2000:], sep="\n")
        if test.returncode != 0:
            sys.exit("the agreement test failed: reordering changes the image")
        if "only the refusal was checked" in test.stdout + test.stderr:
            sys.exit("this device does not offer VK_NV_ray_tracing_invocation_reorder: nothing to measure")
    with tempfile.TemporaryDirectory() as out_dir:
        # One small reordered render first: a device without the extension refuses it by name.
        render(a.neelab, os.path.join(ROOT, "assets", "scenes", "cornell", "cornell.toml"), 16, 1, True, out_dir)
        print("| scene | plain s | reordered s | speed median [range] | fastest ÷ fastest |")
        print("|---|---:|---:|---:|---:|")
        for name in a.scenes.split(","):
            scene = os.path.join(ROOT, "assets", "scenes", name, f"{name}.toml")
            times = {False: [], True: []}
            for r in range(-1, a.rounds):
                for reorder in (False, True):
                    t = render(a.neelab, scene, a.size, a.spp, reorder, out_dir)
                    if r >= 0:
                        times[reorder].append(t)
            ratios = [p / q for p, q in zip(times[False], times[True])]
            print(f"| {name} | {statistics.median(times[False]):.3f} | {statistics.median(times[True]):.3f} | "
                  f"{statistics.median(ratios):.2f}× [{min(ratios):.2f}, {max(ratios):.2f}] | "
                  f"{min(times[False]) / min(times[True]):.2f}× |")


if __name__ == "__main__":
    main()
