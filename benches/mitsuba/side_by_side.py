#!/usr/bin/env python3
"""glimpse `--method pt` against Mitsuba 3 `scalar_rgb` `path`, side by side in one run.

    python3 benches/mitsuba/side_by_side.py [--scenes glass-egg,...] [--resolution 256x256]
        [--spp 1024] [--ref-spp 4096] [--max-depth 16] [--threads 2] [--out out/mitsuba]

For every scene:
  1. Mitsuba renders a high-spp reference (--ref-spp);
  2. Mitsuba and glimpse each render --spp samples per pixel, same resolution, max depth,
     box filter, thread count — alternating, in this one process, so the machine's state is shared;
  3. both --spp images are compared with the Mitsuba reference: image-mean difference and relMSE
     (compare_exr.py), and the glimpse image directly with Mitsuba's at equal spp.
Speed is W·H·spp / render time, where render time excludes scene loading and BVH build for both
(glimpse: EXR attribute renderTimeSeconds; Mitsuba: the mi.render call).
Writes a Markdown table (stdout and OUT/side_by_side.md), JSON, and A|B|diff PNGs.
Needs `pip install mitsuba numpy` and a release build (`cargo build --release`). Never run in CI.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
GLIMPSE = os.path.join(ROOT, "target", "release", "glimpse")
REF_SEED = 1009


def run(cmd: list[str]) -> None:
    print("+", " ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)


def mitsuba(scene: str, spp: int, args, out: str, seed: int = 0) -> float:
    tj = out.replace(".exr", ".time.json")
    run([sys.executable, os.path.join(HERE, "render_mitsuba.py"), scene, "--spp", str(spp), "--seed", str(seed),
         "--max-depth", str(args.max_depth), "--resolution", args.resolution,
         "--threads", str(args.threads), "-o", out, "--time-json", tj])
    with open(tj) as f:
        return float(json.load(f)["render_seconds"])


def glimpse(scene: str, spp: int, args, out: str) -> float:
    run([GLIMPSE, "render", scene, "--method", "pt", "--aov", "lpt", "--spp", str(spp), "--max-depth", str(args.max_depth),
         "--resolution", args.resolution, "--threads", str(args.threads), "--no-intermediates",
         "--quiet", "-o", out])
    # renderTimeSeconds from the EXR header (excludes loading and the BVH build).
    import mitsuba as mi
    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    bmp = mi.Bitmap(out)
    meta = bmp.metadata()
    return float(meta["renderTimeSeconds"])


def compare(a: str, b: str, png: str) -> dict:
    js = a.replace(".exr", f".vs.{os.path.basename(b).replace('.exr', '')}.json")
    run([sys.executable, os.path.join(HERE, "compare_exr.py"), a, b, "--json", js, "--png", png])
    with open(js) as f:
        return json.load(f)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="glass-egg,cornell-bunny,metal-ring,two-rooms")
    ap.add_argument("--resolution", default="256x256")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--ref-spp", type=int, default=2048)
    ap.add_argument("--max-depth", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="timed renders per renderer (median)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "mitsuba"))
    ap.add_argument("--speed-only", action="store_true", help="no reference, no image comparison")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    w, h = (int(x) for x in args.resolution.split("x"))
    rows = []
    for name in args.scenes.split(","):
        scene = os.path.join(ROOT, "scenes", f"{name}.gltf")
        ref = os.path.join(args.out, f"{name}.mitsuba.ref.exr")
        if not args.speed_only and not os.path.exists(ref):
            # Another seed: with the same seed a renderer's first --spp samples would be the
            # reference's own, correlating its test image with the reference.
            mitsuba(scene, args.ref_spp, args, ref, seed=REF_SEED)
        t_m, t_g = [], []
        for _ in range(args.repeats):
            t_m.append(mitsuba(scene, args.spp, args, os.path.join(args.out, f"{name}.mitsuba.exr")))
            t_g.append(glimpse(scene, args.spp, args, os.path.join(args.out, f"{name}.glimpse.exr")))
        g_img = os.path.join(args.out, f"{name}.glimpse.exr")
        m_img = os.path.join(args.out, f"{name}.mitsuba.exr")
        if args.speed_only:
            cg = cm = {"rel_diff_of_mean_luminance": float("nan"), "relmse": float("nan")}
        else:
            cg = compare(g_img, ref, os.path.join(args.out, f"{name}.glimpse_vs_ref.png"))
            cm = compare(m_img, ref, os.path.join(args.out, f"{name}.mitsuba_vs_ref.png"))
        n = w * h * args.spp
        row = {
            "scene": name, "resolution": args.resolution, "spp": args.spp, "ref_spp": args.ref_spp,
            "max_depth": args.max_depth, "threads": args.threads,
            "glimpse_seconds": t_g, "mitsuba_seconds": t_m,
            "glimpse_msamples_per_s": n / statistics.median(t_g) / 1e6,
            "mitsuba_msamples_per_s": n / statistics.median(t_m) / 1e6,
            "glimpse_vs_ref": cg, "mitsuba_vs_ref": cm,
        }
        row["speed_ratio"] = row["glimpse_msamples_per_s"] / row["mitsuba_msamples_per_s"]
        rows.append(row)
        tag = "speed" if args.speed_only else "side_by_side"
        with open(os.path.join(args.out, f"{tag}.json"), "w") as f:
            json.dump(rows, f, indent=2)
    lines = [
        f"| scene | glimpse mean − ref | Mitsuba mean − ref | relMSE glimpse | relMSE Mitsuba | glimpse M spl/s | Mitsuba M spl/s | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {100*r['glimpse_vs_ref']['rel_diff_of_mean_luminance']:+.2f}% | {100*r['mitsuba_vs_ref']['rel_diff_of_mean_luminance']:+.2f}% "
            f"| {r['glimpse_vs_ref']['relmse']:.2e} | {r['mitsuba_vs_ref']['relmse']:.2e} "
            f"| {r['glimpse_msamples_per_s']:.3f} | {r['mitsuba_msamples_per_s']:.3f} | {r['speed_ratio']:.2f}× |")
    table = "\n".join(lines)
    print(table)
    tag = "speed" if args.speed_only else "side_by_side"
    with open(os.path.join(args.out, f"{tag}.md"), "w") as f:
        f.write(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
