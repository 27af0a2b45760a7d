#!/usr/bin/env python3
"""The README's strip of the default run: step 0 (the approximation), the image after a few
seconds, the final image and a converged reference, each labelled with its time and HDR-FLIP.

    python3 benches/readme/strip.py [--fraction 0.25] [--reuse] [--out results/glass-egg.strip.png]

Renders with the release binary (builds it if missing): a 1024-spp reference of glass-egg,
then the default `glimpse render` measured against it; the pictures are the PNGs glimpse
writes beside its EXRs (its own display transform). Needs Pillow (installed if missing).
Not part of CI.
"""
import argparse, csv, os, subprocess, sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def pillow():
    try:
        import PIL  # noqa: F401
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "pillow"])
    from PIL import Image, ImageDraw, ImageFont
    return Image, ImageDraw, ImageFont


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="glass-egg")
    ap.add_argument("--fraction", type=float, default=0.25,
                    help="the middle picture: the step nearest this fraction of the run's time")
    ap.add_argument("--reuse", action="store_true", help="use the run already in --work")
    ap.add_argument("--work", default="out/readme-strip", help="run directory")
    ap.add_argument("--out", default="results/glass-egg.strip.png")
    ap.add_argument("--reference-spp", type=int, default=1024)
    a = ap.parse_args()
    os.chdir(ROOT)
    binary = ROOT / "target/release/glimpse"
    if not binary.exists():
        subprocess.check_call(["cargo", "build", "--release"])
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    ref = work / "reference.exr"
    if not ref.exists():
        subprocess.check_call([str(binary), "reference", a.scene, "--spp", str(a.reference_spp), "-o", str(ref)])
    run = work / "vc+ab.exr"
    if not (a.reuse and run.with_suffix(".csv").exists()):
        subprocess.check_call([str(binary), "render", a.scene, "-o", str(run), "--reference", str(ref)])
    rows = list(csv.DictReader(open(run.with_suffix(".csv"), newline="")))
    steps = [r for r in rows if r["step"] != "final"]
    final = [r for r in rows if r["step"] == "final"][0]
    at = a.fraction * float(final["seconds"])
    middle = min(steps[1:] or steps, key=lambda r: abs(float(r["seconds"]) - at))
    picks = [
        (work / Path(steps[0]["file"]).with_suffix(".png").name, f"step 0 · {float(steps[0]['seconds']):.1f} s", steps[0]["flip"]),
        (work / Path(middle["file"]).with_suffix(".png").name, f"step {middle['step']} · {float(middle['seconds']):.1f} s", middle["flip"]),
        (run.with_suffix(".png"), f"final · {float(final['seconds']):.0f} s", final["flip"]),
        (ref.with_suffix(".png"), f"reference · {a.reference_spp} spp", None),
    ]
    Image, ImageDraw, ImageFont = pillow()
    font = ImageFont.truetype(str(ROOT / "assets/fonts/DejaVuSans.ttf"), 15)
    tiles = [Image.open(p).convert("RGB") for p, _, _ in picks]
    w, h = tiles[0].size
    pad, label = 6, 42
    sheet = Image.new("RGB", (len(tiles) * (w + pad) + pad, h + label + pad), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for k, (tile, (_, text, flip)) in enumerate(zip(tiles, picks)):
        x = pad + k * (w + pad)
        sheet.paste(tile, (x, pad))
        draw.text((x, h + pad + 4), text, fill=(230, 230, 230), font=font)
        if flip:
            draw.text((x, h + pad + 22), f"HDR-FLIP {float(flip):.3f}", fill=(170, 170, 170), font=font)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
    print(f"wrote {out}: " + "; ".join(t for _, t, _ in picks))


if __name__ == "__main__":
    main()
