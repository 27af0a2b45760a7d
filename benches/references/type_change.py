#!/usr/bin/env python3
"""How much each light path type of a reference changed between two references of one scene.

    python3 benches/references/type_change.py OLD.exr NEW.exr [--name SCENE]

Prints a Markdown row per type: the image-mean luminance (Rec. 709) of the `lpt.<type>` layer
in OLD and NEW, their relative change, and the change in σ of the two references' noise (from
their `variance` channels, which hold the variance of each pixel's mean luminance). Also the
beauty image's. Needs `pip install OpenEXR numpy`. Never run in CI.
"""

import argparse
import sys

import numpy as np
import OpenEXR


def load(path):
    with OpenEXR.File(path) as f:
        return {k: np.asarray(v.pixels, dtype=np.float64) for k, v in f.channels().items()}


def lum(rgb):
    return 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--name", default="")
    a = p.parse_args()
    old, new = load(a.old), load(a.new)
    n = old["RGB"].shape[0] * old["RGB"].shape[1]
    # The image mean's standard error, from the per-pixel variance of the mean.
    se = np.sqrt(old["variance"].sum() + new["variance"].sum()) / n
    print(f"| {a.name} type | old mean | new mean | change | change / σ(image mean) |")
    print("|---|---|---|---|---|")
    types = sorted(k for k in new if k.startswith("lpt."))
    for k in types + ["RGB"]:
        if k not in old:
            print(f"| {k} | — | {lum(new[k]).mean():.5f} | new | |", file=sys.stdout)
            continue
        mo, mn = lum(old[k]).mean(), lum(new[k]).mean()
        rel = (mn - mo) / mo * 100 if mo > 0 else float("nan")
        name = "image" if k == "RGB" else k[4:]
        print(f"| {name} | {mo:.5f} | {mn:.5f} | {rel:+.2f} % | {(mn - mo) / se:+.1f} |")


if __name__ == "__main__":
    main()
