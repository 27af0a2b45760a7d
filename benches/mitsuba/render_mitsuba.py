#!/usr/bin/env python3
"""Render a glimpse glTF scene with Mitsuba 3 (variant scalar_rgb) — benchmark peer only.

    python3 render_mitsuba.py SCENE.gltf --spp N --max-depth D [--resolution WxH] [--seed S]
                              [--threads T] [--rr-depth R] -o OUT.exr [--time-json T.json]

Writes OUT.exr (linear RGB, float32, channels R,G,B) and, with --time-json, a JSON record:
render wall time in seconds (mi.render only: scene parsing and BVH build excluded), spp,
resolution, threads, samples/s = W*H*spp / time, CPU time and CPU/wall ratio of the render.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gltf_to_mitsuba as g2m  # noqa: E402


def _cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Render a glimpse glTF scene with Mitsuba 3")
    ap.add_argument("scene")
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--max-depth", type=int, required=True,
                    help="longest path in segments (1 = directly visible emitters only)")
    ap.add_argument("--rr-depth", type=int, default=5)
    ap.add_argument("--resolution", help="WxH (default: scenes[0].extras.width/height)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2,
                    help="Mitsuba/Dr.Jit worker threads (default 2 = this machine's cores)")
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--strict", action="store_true")
    ap.add_argument("-o", "--output", required=True, help="EXR file to write")
    ap.add_argument("--time-json", help="JSON file for timing")
    args = ap.parse_args(argv)

    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    mi.set_log_level(mi.LogLevel.Warn)
    # Mitsuba 3 renders on Dr.Jit's nanothread pool (what `mitsuba -t N` sets).
    dr.set_thread_count(args.threads)
    threads = dr.thread_count()

    w = h = None
    if args.resolution:
        w, h = (int(x) for x in args.resolution.lower().split("x"))

    t_load0 = time.perf_counter()
    d = g2m.load_scene_dict(args.scene, width=w, height=h, spp=args.spp,
                            max_depth=args.max_depth, seed=args.seed, rr_depth=args.rr_depth,
                            strict=args.strict)
    scene = mi.load_dict(d)
    load_s = time.perf_counter() - t_load0
    film = scene.sensors()[0].film()
    W, H = (int(v) for v in film.size())

    cpu0 = _cpu_seconds()
    t0 = time.perf_counter()
    img = mi.render(scene, spp=args.spp, seed=args.seed)
    render_s = time.perf_counter() - t0
    cpu_s = _cpu_seconds() - cpu0

    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    # Mitsuba 3.9.1 deadlocks in Bitmap.write (OpenEXR's IlmThread pool) when the Dr.Jit pool
    # has a single thread: widen it again for the write (the render is done).
    if dr.thread_count() < 2:
        dr.set_thread_count(2)
    bmp = mi.Bitmap(img, pixel_format=mi.Bitmap.PixelFormat.RGB)
    bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    bmp.write(args.output)

    import numpy as np

    arr = np.array(img)
    rec = {
        "renderer": "mitsuba3",
        "mitsuba_version": mi.__version__,
        "drjit_version": dr.__version__,
        "variant": mi.variant(),
        "scene": os.path.abspath(args.scene),
        "output": os.path.abspath(args.output),
        "width": W,
        "height": H,
        "spp": args.spp,
        "max_depth": args.max_depth,
        "rr_depth": args.rr_depth,
        "seed": args.seed,
        "threads": threads,
        "render_seconds": render_s,
        "load_seconds": load_s,
        "samples_per_second": W * H * args.spp / render_s if render_s > 0 else None,
        "cpu_seconds": cpu_s,
        "cpu_over_wall": cpu_s / render_s if render_s > 0 else None,
        "mean_rgb": [float(v) for v in arr.reshape(-1, arr.shape[-1])[:, :3].mean(axis=0)],
        "nonfinite_pixels": int((~np.isfinite(arr)).any(axis=-1).sum()),
        "host": platform.node(),
        "cpu_count": os.cpu_count(),
    }
    print(f"{os.path.basename(args.scene)}: {W}x{H} {args.spp} spp max_depth {args.max_depth}: "
          f"{render_s:.3f} s render ({load_s:.3f} s load), {threads} threads, "
          f"{rec['samples_per_second']:.4g} samples/s, cpu/wall {rec['cpu_over_wall']:.2f}, "
          f"mean {rec['mean_rgb']}")
    if args.time_json:
        os.makedirs(os.path.dirname(os.path.abspath(args.time_json)), exist_ok=True)
        with open(args.time_json, "w") as f:
            json.dump(rec, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
