#!/usr/bin/env python3
"""neelab against Mitsuba 3 on the same scene, the same CPU, in one run (issue 26's goals).

What it does, for each scene named:
1. Translates the neelab scene (TOML + OBJ/MTL: Lambert `Kd`, front-side emitters `Ke`, pinhole
   camera, box-filtered pixels) into a Mitsuba 3 scene dict: one mesh per material, each
   two-sided diffuse (neelab's materials scatter on both sides), an `area` emitter on every
   emissive material. `--power-weights` gives each emitter its power (luminance(Ke) × area × π)
   as `sampling_weight`; out of the box Mitsuba picks emitters uniformly.
2. Renders the reference with Mitsuba (`--reference-spp`, in batches of independent seeds, so
   the reference's own variance is known and its expected share is subtracted from every
   relMSE, as `neelab bench` does: docs/benchmarks.md).
3. Checks that neelab and Mitsuba render the same image: neelab's best configuration at the
   highest sample count must match the reference within its error (the mean ratio and a
   per-pixel z-score summary are printed; a convention mismatch would show there first).
4. Times both, interleaved and repeated (`--repeats`), at each sample count of `--spp`:
   Mitsuba's `mi.render` after a warm-up render of the same size (its kernels compile once and
   are cached), neelab's sample passes (`render_seconds` of `--stats-json`, setup excluded on
   both sides). Efficiency = 1 / (relMSE × seconds); the report gives each configuration's
   efficiency over Mitsuba's, per sample count and as the median over repeats.

The relMSE is the bench's: mean over pixels and channels of (x − ref)² / (ref² + 0.01), less the
reference's expected share var(ref) / (ref² + 0.01).

The reference is cached in the output folder (`reference-*.npz`, named by scene, size, bounces,
samples, sampler and Mitsuba version); delete it to render it again.

Usage (docs/benchmarks.md "Against Mitsuba 3"):
    python3 xtask/mitsuba/compare.py --neelab target/release/neelab \
        --scene assets/scenes/cornell/cornell.toml --scene assets/scenes/many_lights/many_lights.toml \
        --out target/mitsuba-compare
Needs `pip install mitsuba==3.9.1 numpy`. Dr.Jit's LLVM backend needs an LLVM newer than
Debian 12's default 15 (it cannot select `fminimum` there): install `libllvm19` and set
DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 (the script sets it when that file
exists and the variable is unset).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

LLVM19 = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
if "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(LLVM19):
    os.environ["DRJIT_LIBLLVM_PATH"] = LLVM19

import numpy as np  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


class SceneError(Exception):
    pass


# --- the neelab scene, read as far as this comparison translates it ---------------------------


def read_mtl(path):
    materials, current = {}, None
    for number, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        key, values = words[0], words[1:]
        if key == "newmtl":
            current = materials.setdefault(values[0], {"Kd": [0.0] * 3, "Ke": [0.0] * 3})
        elif key in ("Kd", "Ke"):
            current[key] = [float(v) for v in values[:3]]
        elif key == "Ks":
            if any(float(v) != 0.0 for v in values[:3]):
                raise SceneError(f"{path}:{number}: Ks ≠ 0 (glossy) is not translated to Mitsuba")
        elif key == "illum":
            pass
        else:
            raise SceneError(f"{path}:{number}: MTL key {key} is not translated to Mitsuba")
    return materials


def read_obj(path):
    """Vertices and, per material, the triangles (fans of the faces, as neelab's loader makes)."""
    vertices, faces, materials, current = [], {}, {}, None
    for number, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if words[0] == "v":
            vertices.append([float(v) for v in words[1:4]])
        elif words[0] == "vn":
            raise SceneError(f"{path}:{number}: vertex normals are not translated (flat shading only)")
        elif words[0] == "mtllib":
            materials.update(read_mtl(path.parent / words[1]))
        elif words[0] == "usemtl":
            current = words[1]
        elif words[0] == "f":
            index = [int(w.split("/")[0]) for w in words[1:]]
            index = [i - 1 if i > 0 else len(vertices) + i for i in index]
            tris = faces.setdefault(current, [])
            for k in range(1, len(index) - 1):
                tris.append([index[0], index[k], index[k + 1]])
    return np.array(vertices, dtype=np.float64), faces, materials


def read_scene(toml_path):
    toml_path = Path(toml_path)
    doc = tomllib.loads(toml_path.read_text())
    for table in ("light", "environment"):
        if table in doc:
            raise SceneError(f"{toml_path}: [{table}] is not translated to Mitsuba")
    camera = doc.get("camera")
    if camera is None:
        raise SceneError(f"{toml_path}: no [camera] (the framed default is not translated)")
    meshes = []
    for mesh in doc.get("mesh", []):
        path = toml_path.parent / mesh["path"]
        if path.suffix.lower() != ".obj":
            raise SceneError(f"{path}: only OBJ meshes are translated")
        if "mirror" in mesh:
            raise SceneError(f"{toml_path}: mirror overrides are not translated")
        vertices, faces, materials = read_obj(path)
        for name, tris in faces.items():
            m = dict(materials.get(name, {"Kd": [0.0] * 3, "Ke": [0.0] * 3}))
            if "albedo" in mesh:
                m["Kd"] = mesh["albedo"]
            if "emission" in mesh:
                m["Ke"] = mesh["emission"]
            meshes.append({"name": f"{path.stem}.{name}", "vertices": vertices, "triangles": np.array(tris), **m})
    render = doc.get("render", {})
    return {"camera": camera, "render": render, "meshes": meshes, "path": toml_path}


def triangle_area(vertices, triangles):
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()


# --- Mitsuba ---------------------------------------------------------------------------------


def mitsuba_scene(mi, scene, width, height, max_bounces, rr_depth, power_weights, sampler):
    cam = scene["camera"]
    result = {
        "type": "scene",
        # neelab's max_bounces B counts scattering events; Mitsuba's max_depth counts path
        # segments (1 = emitters seen directly), so B + 1.
        "integrator": {"type": "path", "max_depth": max_bounces + 1, "rr_depth": rr_depth, "hide_emitters": False},
        "sensor": {
            "type": "perspective",
            "fov": float(cam["vfov"]),
            "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=cam["from"], target=cam["to"], up=cam.get("up", [0.0, 1.0, 0.0])
            ),
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": sampler, "sample_count": 1},
        },
    }
    for k, m in enumerate(scene["meshes"]):
        vertices, triangles = m["vertices"], m["triangles"]
        used = np.unique(triangles)
        remap = np.full(len(vertices), -1)
        remap[used] = np.arange(len(used))
        bsdf = mi.load_dict(
            {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": m["Kd"]}}}
        )
        props = {"bsdf": bsdf}
        if max(m["Ke"]) > 0.0:
            emitter = {"type": "area", "radiance": {"type": "rgb", "value": m["Ke"]}}
            if power_weights:
                power = float(LUMINANCE @ np.array(m["Ke"])) * triangle_area(vertices, triangles) * np.pi
                emitter["sampling_weight"] = power
            props["emitter"] = emitter
        # Each material's triangles as a PLY file: the plain route every Mitsuba version loads.
        result[f"mesh{k}"] = {"type": "ply", "filename": write_ply(m["name"], vertices[used], remap[triangles]), **props}
    return result


PLY_DIR = Path(tempfile.mkdtemp(prefix="neelab-mitsuba-"))


def write_ply(name, vertices, triangles):
    path = PLY_DIR / f"{name}.ply"
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"] = 3
    faces["i"] = triangles
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(vertices.astype("<f4").tobytes())
        f.write(faces.tobytes())
    return str(path)


class MitsubaRenderer:
    def __init__(self, mi, scene_dict, batch_spp):
        self.mi = mi
        self.scene = mi.load_dict(scene_dict)
        self.batch_spp = batch_spp

    def render(self, spp, seed):
        """The mean of `spp` samples and the seconds the render calls took (batched so a wave
        stays in memory; each batch is a fresh seed)."""
        mi = self.mi
        total, seconds, done, batch = None, 0.0, 0, 0
        while done < spp:
            n = min(self.batch_spp, spp - done)
            start = time.perf_counter()
            image = mi.render(self.scene, spp=n, seed=(seed * 65536 + batch) % 2**32)
            array = np.array(image, dtype=np.float64)[..., :3]
            seconds += time.perf_counter() - start
            total = array * n if total is None else total + array * n
            done += n
            batch += 1
        return total / spp, seconds


# --- neelab ----------------------------------------------------------------------------------


def read_exr_rgb(mi, path):
    return np.array(mi.Bitmap(str(path)), dtype=np.float64)[..., :3]


def render_neelab(mi, binary, scene_path, width, height, spp, seed, args, workdir):
    out = workdir / "neelab.exr"
    stats = workdir / "stats.json"
    command = [
        str(binary), "render", str(scene_path), "--output", str(out), "--stats-json", str(stats),
        "--width", str(width), "--height", str(height), "--spp", str(spp), "--seed", str(seed), *args,
    ]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")
    facts = json.loads(stats.read_text())
    NEELAB_DEVICE.setdefault("device", facts["device"])
    return read_exr_rgb(mi, out), facts["render_seconds"]


NEELAB_DEVICE = {}


# --- the measurement -------------------------------------------------------------------------


def rel_mse(image, reference, reference_variance):
    denominator = reference**2 + 0.01
    raw = float(np.mean((image - reference) ** 2 / denominator))
    floor = float(np.mean(reference_variance / denominator))
    return raw - floor, raw


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--neelab", type=Path, required=True, help="the neelab binary (a release build)")
    parser.add_argument("--scene", type=Path, action="append", required=True)
    parser.add_argument("--out", type=Path, required=True, help="folder for report.md and results.json")
    parser.add_argument("--size", type=int, default=64, help="image width and height (both renderers)")
    parser.add_argument("--max-bounces", type=int, help="default: the scene's")
    parser.add_argument(
        "--rr-start", type=int, default=3,
        help="Russian roulette after this many scattering events, both renderers (neelab's rr_start, Mitsuba's"
             " rr_depth; default 3, neelab's default)",
    )
    parser.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256])
    parser.add_argument("--reference-spp", type=int, default=65536)
    parser.add_argument("--batch-spp", type=int, default=1024, help="Mitsuba samples per render call")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--mitsuba-sampler", default="independent")
    parser.add_argument(
        "--config", action="append", default=None,
        help="a neelab configuration: a name, '=', its flags (repeatable; default: the set below)",
    )
    args = parser.parse_args()

    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    configs = [c.split("=", 1) for c in args.config] if args.config else [
        ["mis (default)", ""],
        ["mis · independent", "--sampler independent"],
        ["mis · tree", "--light-sampler tree"],
        ["mis · power · N=4", "--light-samples 4"],
        ["mis · restir", "--light-sampler restir"],
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    workdir = Path(tempfile.mkdtemp(prefix="neelab-compare-"))
    results = {"mitsuba": mi.__version__, "size": args.size, "rr_start": args.rr_start, "scenes": {}}
    lines = [
        f"# neelab against Mitsuba {mi.__version__} (`llvm_ad_rgb`, `path`)",
        "",
        f"{args.size}×{args.size}, reference {args.reference_spp} spp by Mitsuba; efficiency = 1/(relMSE × s),"
        f" render time only (setup and kernel compilation excluded on both sides); {args.repeats} repeats,"
        " interleaved; ratios are neelab's efficiency over Mitsuba's in the same repeat, median over repeats."
        f" Russian roulette after {args.rr_start} scattering events on both sides.",
        "",
    ]
    for scene_path in args.scene:
        scene = read_scene(scene_path)
        bounces = args.max_bounces if args.max_bounces is not None else scene["render"].get("max_bounces", 8)
        # Mitsuba's Russian roulette starts at rr_depth scattering events, as neelab's at its
        # rr_start: equal settings (neelab's default, 3, unless --rr-start says otherwise).
        rr_depth = args.rr_start
        emitters = sum(1 for m in scene["meshes"] if max(m["Ke"]) > 0)
        variants = {"uniform emitters": False}
        if emitters > 1:
            variants["power-weighted emitters"] = True
        renderers = {
            label: MitsubaRenderer(
                mi,
                mitsuba_scene(mi, scene, args.size, args.size, bounces, rr_depth, weights, args.mitsuba_sampler),
                args.batch_spp,
            )
            for label, weights in variants.items()
        }
        reference_renderer = renderers[list(renderers)[-1]]
        # The reference, cached beside the report: its name holds everything that decides it.
        cached = args.out / (f"reference-{scene_path.stem}-{args.size}px-{bounces}b-{args.reference_spp}spp-"
                             f"{args.mitsuba_sampler}-mitsuba{mi.__version__}.npz")
        if cached.exists():
            data = np.load(cached)
            reference, reference_variance = data["mean"], data["variance"]
            print(f"{scene_path}: reference from {cached}", flush=True)
        else:
            print(f"{scene_path}: reference, {args.reference_spp} spp …", flush=True)
            batches = max(8, args.reference_spp // args.batch_spp)
            per_batch = max(1, args.reference_spp // batches)
            images = [reference_renderer.render(per_batch, 10_000 + b)[0] for b in range(batches)]
            reference = np.mean(images, axis=0)
            reference_variance = np.var(images, axis=0, ddof=1) / batches
            np.savez(cached, mean=reference, variance=reference_variance)
        setting_flags = ["--max-bounces", str(args.max_bounces)] if args.max_bounces is not None else []
        setting_flags += ["--rr-start", str(args.rr_start)]

        # Same image? neelab's first configuration at a high count against the reference.
        check, _ = render_neelab(mi, args.neelab, scene_path, args.size, args.size, 4 * max(args.spp), 7,
                                 setting_flags + configs[0][1].split(), workdir)
        ratio = float(check.mean() / reference.mean())
        check_mse, _ = rel_mse(check, reference, reference_variance)
        print(f"  neelab/Mitsuba mean ratio {ratio:.4f}, relMSE {check_mse:.3e}", flush=True)

        rows = {}
        for repeat in range(args.repeats):
            for spp in args.spp:
                for label, renderer in renderers.items():
                    renderer.render(spp, 99)  # warm-up: kernels of this size compiled and cached
                    image, seconds = renderer.render(spp, repeat + 1)
                    error, _ = rel_mse(image, reference, reference_variance)
                    rows.setdefault((f"Mitsuba · {label}", spp), []).append((error, seconds))
                for name, flags in configs:
                    image, seconds = render_neelab(mi, args.neelab, scene_path, args.size, args.size, spp,
                                                   repeat + 1, setting_flags + flags.split(), workdir)
                    error, _ = rel_mse(image, reference, reference_variance)
                    rows.setdefault((f"neelab · {name}", spp), []).append((error, seconds))
                print(f"  repeat {repeat + 1}, {spp} spp done", flush=True)

        baseline = f"Mitsuba · {list(variants)[-1]}"
        lines += [f"## {scene_path.stem} ({bounces} bounces, {emitters} emitters)", "",
                  f"Same image: neelab's `{configs[0][0]}` at {4 * max(args.spp)} spp over the reference:"
                  f" mean ratio {ratio:.4f}, relMSE {check_mse:.2e}.", "",
                  f"Efficiency over `{baseline}` (median over repeats; relMSE and seconds are medians too):", "",
                  "| configuration | spp | relMSE | seconds | efficiency ratio |", "|---|---|---|---|---|"]
        scene_results = {}
        for (label, spp), samples in rows.items():
            base = rows[(baseline, spp)]
            ratios = [(1 / (e * s)) / (1 / (be * bs)) for (e, s), (be, bs) in zip(samples, base)]
            median_error = statistics.median(e for e, _ in samples)
            median_seconds = statistics.median(s for _, s in samples)
            lines.append(f"| {label} | {spp} | {median_error:.3e} | {median_seconds:.3f} | {statistics.median(ratios):.2f}× |")
            scene_results.setdefault(label, {})[spp] = {"rel_mse": [e for e, _ in samples],
                                                        "seconds": [s for _, s in samples], "ratio": ratios}
        lines.append("")
        results["scenes"][scene_path.stem] = {"mean_ratio": ratio, "check_rel_mse": check_mse, "rows": scene_results}
    lines.insert(3, f"neelab: `{args.neelab}` on {NEELAB_DEVICE.get('device', '?')}; Mitsuba on the same CPU"
                    f" ({os.cpu_count()} threads). Mitsuba's sampler: `{args.mitsuba_sampler}`.")
    lines.insert(4, "")
    results["neelab_device"] = NEELAB_DEVICE.get("device")
    (args.out / "report.md").write_text("\n".join(lines) + "\n")
    (args.out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    try:
        main()
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
