"""Peer: progressive path tracing denoised with Intel Open Image Denoise at every pass.

Never run by CI. Needs `pip install pyoidn mitsuba` (mitsuba only reads and writes the EXRs).

    glimpse render SCENE --method pt --time 40 --reference REF.exr -o RUN/pt.exr
    python3 benches/oidn/denoise_pt.py RUN/pt.csv REF.exr [-o RUN/pt+oidn.csv]
    glimpse chart error RUN/*.csv -o chart

For every intermediate image of the pt run's CSV log it denoises the image (OIDN `RT` filter,
HDR, colour only, quality high, CPU), measures the denoise time, and judges the result with
`glimpse compare` (the same relMSE and HDR-FLIP as the runs' own logs). The output CSV has the
log's columns; `seconds` is the pass's render time plus that image's denoise time: when a user
looks at pass n, that is when its denoised image exists (denoising every pass as it arrives
would also delay the following passes by the denoise times before them; the second line of the
summary gives that cumulative total).
"""
import argparse, csv, os, re, subprocess, sys, time

import numpy as np
import pyoidn
import mitsuba as mi

mi.set_variant("scalar_rgb")
GLIMPSE = os.environ.get("GLIMPSE", os.path.join(os.path.dirname(__file__), "../../target/release/glimpse"))


def read_rgb(path):
    bmp = mi.Bitmap(path)
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    arr = np.array(bmp, dtype=np.float32)
    return np.ascontiguousarray(np.stack([arr[:, :, names.index(c)] for c in "RGB"], axis=2))


def compare(test, ref):
    out = subprocess.run([GLIMPSE, "compare", test, ref], capture_output=True, text=True, check=True).stdout
    m = re.search(r"relMSE ([0-9.eE+-]+)\s+HDR-FLIP ([0-9.eE+-]+)", out)
    if not m:
        sys.exit(f"cannot read `glimpse compare` output: {out!r}")
    feats = {f: re.search(f"{f} error ([0-9.eE+-]+)", out) for f in ("shadow", "caustic")}
    feats = {f"{f}_error": (v.group(1) if v else "") for f, v in feats.items()}
    return float(m.group(1)), float(m.group(2)), feats


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("log", help="the CSV log of a `glimpse render --method pt` run")
    ap.add_argument("reference", help="the reference EXR")
    ap.add_argument("-o", "--output", help="output CSV (default: <log dir>/pt+oidn.csv)")
    a = ap.parse_args()
    run_dir = os.path.dirname(os.path.abspath(a.log))
    out_csv = a.output or os.path.join(run_dir, "pt+oidn.csv")
    den_dir = os.path.join(run_dir, "oidn")
    os.makedirs(den_dir, exist_ok=True)
    rows = [r for r in csv.DictReader(open(a.log)) if r["step"] != "final"]
    pyoidn.denoise(np.zeros((8, 8, 3), np.float32), hdr=True)  # warm the device and filter up
    out, total = [], 0.0
    for r in rows:
        src = os.path.join(run_dir, r["file"])
        img = read_rgb(src)
        t0 = time.perf_counter()
        den = pyoidn.denoise(img, hdr=True, quality="high")
        dt = time.perf_counter() - t0
        total += dt
        dst = os.path.join(den_dir, r["file"])
        mi.Bitmap(np.ascontiguousarray(den), mi.Bitmap.PixelFormat.RGB).write(dst + ".tmp.exr")
        os.replace(dst + ".tmp.exr", dst)
        relmse, flip, feats = compare(dst, a.reference)
        out.append({**r, "seconds": f"{float(r['seconds']) + dt:.6f}", "file": f"oidn/{r['file']}",
                    "component": f"denoised in {dt:.3f} s", "relmse": f"{relmse:.6f}", "flip": f"{flip:.6f}",
                    **feats})
        print(f"{r['file']}: {r['spp']} spp, denoise {dt:.3f} s, relMSE {relmse:.4f}, FLIP {flip:.4f}")
    with open(out_csv + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(out)
    os.replace(out_csv + ".tmp", out_csv)
    print(f"wrote {out_csv}: {len(out)} images, denoise total {total:.2f} s")


if __name__ == "__main__":
    main()
