#!/usr/bin/env python3
"""Compare two linear EXR images (benchmark peer only).

    python3 compare_exr.py A.exr B.exr [--json OUT.json] [--png SIDE.png] [--exposure EV]
    python3 compare_exr.py A.exr --png A.png          # just convert one image to an sRGB PNG

B is the reference. Only the R,G,B channels are read (the un-layered ones; glimpse's extra
channels such as `variance` and any `layer.R` layers are ignored unless --layer-a/--layer-b name
a layer). Printed: per-channel means of A and B, the relative difference of the means
(mean_A - mean_B) / mean_B, and relMSE = mean over pixels and channels of
(a - b)^2 / (b^2 + 1e-2). The PNG shows A | B | |A-B| (sRGB, clamped; the difference is
scaled by --diff-scale).
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import zlib

import numpy as np


def read_exr_rgb(path: str, layer: str | None = None) -> np.ndarray:
    """(H, W, 3) float64 array of the R,G,B channels (of `layer`, if given)."""
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    bmp = mi.Bitmap(path)
    st = bmp.struct_()
    names = [st[i].name for i in range(bmp.channel_count())]
    arr = np.array(bmp).astype(np.float64)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    prefix = f"{layer}." if layer else ""
    want = [prefix + c for c in "RGB"]
    if not all(w in names for w in want):
        if layer is None:
            # a single-layer file whose RGB channels all carry a layer prefix
            layers = sorted({n.rsplit(".", 1)[0] for n in names if n.endswith(".R") and "." in n})
            cands = [l for l in layers if all(f"{l}.{c}" in names for c in "RGB")]
            if len(cands) == 1:
                print(f"note: {path}: no bare R,G,B; using layer '{cands[0]}'", file=sys.stderr)
                want = [f"{cands[0]}.{c}" for c in "RGB"]
            elif names in (["Y"], ["L"]):
                return np.repeat(arr[:, :, :1], 3, axis=2)
            else:
                raise SystemExit(f"{path}: no R,G,B channels (has {names})")
        else:
            raise SystemExit(f"{path}: no channels {want} (has {names})")
    return np.stack([arr[:, :, names.index(w)] for w in want], axis=2)


def rel_mse(a: np.ndarray, b: np.ndarray, eps: float = 1e-2) -> float:
    return float(np.mean((a - b) ** 2 / (b * b + eps)))


def _srgb8(lin: np.ndarray) -> np.ndarray:
    x = np.clip(np.nan_to_num(lin, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return (np.clip(s, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_png(path: str, rgb8: np.ndarray) -> None:
    """Minimal RGB8 PNG writer (zlib + crc32, no dependencies)."""
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n"
           + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as f:
        f.write(png)


def _upscale(img: np.ndarray, min_size: int = 256) -> np.ndarray:
    k = max(1, int(np.ceil(min_size / max(img.shape[0], img.shape[1]))))
    return np.repeat(np.repeat(img, k, axis=0), k, axis=1) if k > 1 else img


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Compare two linear EXR images (B = reference)")
    ap.add_argument("a")
    ap.add_argument("b", nargs="?")
    ap.add_argument("--json", help="write the numbers as JSON")
    ap.add_argument("--png", help="A | B | |A-B| side by side (or just A with one image)")
    ap.add_argument("--exposure", type=float, default=0.0, help="EV applied before sRGB")
    ap.add_argument("--diff-scale", type=float, default=4.0)
    ap.add_argument("--upscale", type=int, default=256,
                    help="nearest-neighbour upscale small images to at least this size in the PNG")
    ap.add_argument("--layer-a")
    ap.add_argument("--layer-b")
    args = ap.parse_args(argv)

    a = read_exr_rgb(args.a, args.layer_a)
    scale = 2.0 ** args.exposure
    mean_a = a.reshape(-1, 3).mean(axis=0)
    res = {"a": args.a, "a_size": [a.shape[1], a.shape[0]], "mean_a": mean_a.tolist(),
           "nonfinite_a": int((~np.isfinite(a)).sum())}
    if args.b is None:
        print(f"{args.a}: {a.shape[1]}x{a.shape[0]} mean R,G,B = "
              + ", ".join(f"{v:.6g}" for v in mean_a))
        if args.png:
            write_png(args.png, _upscale(_srgb8(a * scale), args.upscale))
            print(f"wrote {args.png}")
    else:
        b = read_exr_rgb(args.b, args.layer_b)
        if a.shape != b.shape:
            raise SystemExit(f"size mismatch: {args.a} {a.shape[1]}x{a.shape[0]} vs "
                             f"{args.b} {b.shape[1]}x{b.shape[0]}")
        mean_b = b.reshape(-1, 3).mean(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(mean_b != 0, (mean_a - mean_b) / mean_b, np.nan)
        lum = lambda m: float(0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2])  # noqa: E731
        la, lb = lum(mean_a), lum(mean_b)
        res.update({
            "b": args.b, "mean_b": mean_b.tolist(),
            "rel_diff_of_means": [None if not np.isfinite(r) else float(r) for r in rel],
            "rel_diff_of_mean_luminance": (la - lb) / lb if lb != 0 else None,
            "relmse": rel_mse(a, b),
            "relmse_per_channel": [rel_mse(a[..., c], b[..., c]) for c in range(3)],
            "rmse": float(np.sqrt(np.mean((a - b) ** 2))),
            "nonfinite_b": int((~np.isfinite(b)).sum()),
        })
        print(f"A = {args.a}\nB = {args.b} (reference), {a.shape[1]}x{a.shape[0]}")
        print("          R           G           B")
        print("mean A  " + " ".join(f"{v:11.6g}" for v in mean_a))
        print("mean B  " + " ".join(f"{v:11.6g}" for v in mean_b))
        print("rel.dif " + " ".join(f"{v:+11.4%}" for v in rel))
        print(f"rel. diff of mean luminance: {res['rel_diff_of_mean_luminance']:+.4%}")
        print(f"relMSE = {res['relmse']:.6g}   (per channel "
              + ", ".join(f"{v:.4g}" for v in res["relmse_per_channel"]) + ")")
        if args.png:
            diff = np.abs(a - b) * args.diff_scale
            sep = np.ones((a.shape[0], max(1, a.shape[1] // 32), 3))
            side = np.concatenate([a * scale, sep, b * scale, sep, diff * scale], axis=1)
            write_png(args.png, _upscale(_srgb8(side), args.upscale))
            print(f"wrote {args.png}  (A | B | |A-B| x {args.diff_scale:g})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
