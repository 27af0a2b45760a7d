#!/usr/bin/env python3
"""glimpse's mean shift side by side with OpenCV and scikit-image on the synthetic images.

Never run in CI. Needs `pip install opencv-python-headless scikit-image numpy` and a release
build (`cargo build --release`). Run from the repository root:

    python3 benches/segment/peers.py [--per-set 4] [--repeats 3] [--out out/segment-peers]
                                     [--truth resolvable]

The images and their ground truth come from glimpse's own generator
(`glimpse bench synthetic -o DIR`, NumPy files read here). Per image and method it scores the
adjusted Rand index against the ground truth and times the segmentation alone (no file I/O, no
process start): glimpse's time is what `glimpse segment` reports, the peers' is measured around
their calls. Medians over the repeats, then the median and mean over the images of each set.
`--truth resolvable` scores against `<name>.resolvable.*` instead: the truth split where its
parts meet only through passages narrower than the blur (`synthetic::resolvable_truth`).

Methods (one range bandwidth hr per set, hs = 5 pixels everywhere):
* glimpse meanshift, `--preset glimpse` (every refinement without geometry), `--preset edison`
  and `--preset robust` (fusion by region means, boundary refinement), the last also with
  `--near-zero` (the thesis's §5.6.2 protection, for the shadow set's exact zeros);
* OpenCV `pyrMeanShiftFiltering(sp=5, sr=255·hr, maxLevel=0)` on the 8-bit image, then the
  8-connected regions of equal filtered value (`skimage.measure.label`) — no fusion, no pruning;
* scikit-image `quickshift(kernel_size=5, max_dist=60, ratio=3/hr)` on the grey image as RGB
  (the best of a small sweep — kernel 3/5, max_dist 10–60, ratio 1–300 — on the first image of
  the shapes, Mondrian and shadow sets; quickshift is a superpixel method and has no pruning).
"""

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GLIMPSE = ROOT / "target" / "release" / "glimpse"


def ari(a, b):
    """Adjusted Rand index of two label arrays (Hubert & Arabie)."""
    a = np.asarray(a).ravel().astype(np.int64)
    b = np.asarray(b).ravel().astype(np.int64)
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    pairs = ai * (bi.max() + 1) + bi
    _, nij = np.unique(pairs, return_counts=True)
    comb = lambda n: n * (n - 1) / 2.0
    sum_ij = comb(nij.astype(np.float64)).sum()
    sum_a = comb(np.bincount(ai).astype(np.float64)).sum()
    sum_b = comb(np.bincount(bi).astype(np.float64)).sum()
    n = comb(float(a.size))
    expected = sum_a * sum_b / n
    top = 0.5 * (sum_a + sum_b)
    if top == expected:
        return 1.0
    return (sum_ij - expected) / (top - expected)


def run_glimpse(exr, truth, hr, preset, *extra):
    out = subprocess.run(
        [str(GLIMPSE), "segment", str(exr), "--hr", str(hr), "--preset", preset,
         "--truth", str(truth), "--threads", "2", "--quiet", *extra],
        capture_output=True, text=True, check=True).stdout
    t = float(re.search(r"regions in ([0-9.]+) ms", out).group(1)) / 1e3
    score = float(re.search(r"adjusted Rand index against .*: ([-0-9.]+)", out).group(1))
    return t, score


def run_opencv(img, truth, hr):
    import cv2
    from skimage.measure import label
    u8 = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    bgr = np.dstack([u8, u8, u8])
    t0 = time.perf_counter()
    filtered = cv2.pyrMeanShiftFiltering(bgr, sp=5, sr=255.0 * hr, maxLevel=0)
    labels = label(filtered[:, :, 0].astype(np.int32) + 1, background=0, connectivity=2)
    t = time.perf_counter() - t0
    return t, ari(labels, truth)


def run_quickshift(img, truth, hr):
    from skimage.segmentation import quickshift
    rgb = np.dstack([img, img, img]).astype(np.float64)
    t0 = time.perf_counter()
    labels = quickshift(rgb, kernel_size=5, max_dist=60, ratio=3.0 / hr, convert2lab=False)
    t = time.perf_counter() - t0
    return t, ari(labels, truth)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--per-set", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None, help="keep the synthetic images here")
    ap.add_argument("--truth", choices=["truth", "resolvable"], default="truth",
                    help="which ground truth to score against")
    args = ap.parse_args()
    if not GLIMPSE.exists():
        sys.exit(f"{GLIMPSE} missing: run `cargo build --release` first")
    import cv2
    cv2.setNumThreads(2)
    tmp = tempfile.TemporaryDirectory()
    data = Path(args.out or tmp.name)
    subprocess.run([str(GLIMPSE), "bench", "synthetic", "-o", str(data), "--per-set",
                    str(args.per_set)], check=True, capture_output=True)
    index = json.loads((data / "index.json").read_text())
    methods = {
        "glimpse (glimpse preset)": lambda e, tr, im, t, hr: run_glimpse(e, tr, hr, "glimpse"),
        "glimpse (edison preset)": lambda e, tr, im, t, hr: run_glimpse(e, tr, hr, "edison"),
        "glimpse (robust preset)": lambda e, tr, im, t, hr: run_glimpse(e, tr, hr, "robust"),
        "glimpse (robust, --near-zero)":
            lambda e, tr, im, t, hr: run_glimpse(e, tr, hr, "robust", "--near-zero"),
        "OpenCV pyrMeanShiftFiltering + CC": lambda e, tr, im, t, hr: run_opencv(im, t, hr),
        "scikit-image quickshift": lambda e, tr, im, t, hr: run_quickshift(im, t, hr),
    }
    results = {}  # (set, method) -> list of (time, ari)
    for entry in index:
        name, hr = entry["name"], entry["hr"]
        img = np.load(data / f"{name}.npy")
        truth = np.load(data / f"{name}.{args.truth}.npy")
        exr, truth_exr = data / f"{name}.exr", data / f"{name}.{args.truth}.exr"
        for m, f in methods.items():
            runs = [f(exr, truth_exr, img, truth, hr) for _ in range(args.repeats)]
            t = statistics.median(r[0] for r in runs)
            results.setdefault((entry["set"], entry["width"], hr, m), []).append((t, runs[0][1]))
            print(f"{name:22} {m:36} {t * 1e3:9.1f} ms  ARI {runs[0][1]:.4f}", file=sys.stderr)
    print("| set | size | hr | method | ARI median | ARI mean | ARI min | time median |")
    print("|---|---|---|---|---|---|---|---|")
    for (s, w, hr, m), rs in results.items():
        aris = [r[1] for r in rs]
        ts = [r[0] for r in rs]
        print(f"| {s} | {w}² | {hr:.3g} | {m} | {statistics.median(aris):.3f} | "
              f"{statistics.mean(aris):.3f} | {min(aris):.3f} | {statistics.median(ts) * 1e3:.1f} ms |")


if __name__ == "__main__":
    main()
