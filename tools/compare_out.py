#!/usr/bin/env python3
"""Compares two `mountfrf paper --out` directories number by number.

Usage: tools/compare_out.py BEFORE AFTER [--rel 1e-9]

Every CSV cell, JSON number and number in a markdown file is compared; text must match
exactly; PNG images by their decoded pixels where Pillow is there (else by their bytes). Prints, per file, the largest relative difference |a - b| / max(|a|, |b|, floor) and
where it is; exits 1 if a file is missing, a row count or a text differs, or a difference
exceeds --rel. The floor (1e-12 of the column's largest magnitude in a CSV) keeps values that
are zero up to roundoff from counting as relative changes.

The second solver's agreement figures are roundoff by design (1e-13 .. 1e-16): where both
values are below 1e-10 they are compared absolutely (their difference must stay below --rel),
and `worst_freq_hz`, the frequency where that roundoff happens to peak, is not compared.
"""
ROUNDOFF = 1e-10
import json, math, os, re, sys

NUM = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def rel(a, b, scale):
    d = abs(a - b)
    if d == 0.0:
        return 0.0
    return d / max(abs(a), abs(b), 1e-12 * scale, 1e-300)


def cmp_csv(pa, pb):
    la = open(pa).read().splitlines()
    lb = open(pb).read().splitlines()
    if len(la) != len(lb):
        return None, f"{len(la)} vs {len(lb)} lines"
    rows_a = [l.split(",") for l in la]
    rows_b = [l.split(",") for l in lb]
    scale = {}
    for row in rows_a:
        for c, v in enumerate(row):
            try:
                scale[c] = max(scale.get(c, 0.0), abs(float(v)))
            except ValueError:
                pass
    worst, where = 0.0, ""
    for i, (ra, rb) in enumerate(zip(rows_a, rows_b)):
        if len(ra) != len(rb):
            return None, f"line {i + 1}: {len(ra)} vs {len(rb)} cells"
        for c, (a, b) in enumerate(zip(ra, rb)):
            if a == b:
                continue
            try:
                fa, fb = float(a), float(b)
            except ValueError:
                return None, f"line {i + 1} col {c + 1}: '{a}' vs '{b}'"
            if math.isnan(fa) and math.isnan(fb):
                continue
            r = rel(fa, fb, scale.get(c, 0.0))
            if r > worst:
                worst, where = r, f"line {i + 1} col {c + 1}: {a} vs {b}"
    return worst, where


def walk(a, b, path, out):
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            out["text"] = f"{path}: keys {sorted(set(a) ^ set(b))}"
            return
        for k in a:
            walk(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out["text"] = f"{path}: {len(a)} vs {len(b)} items"
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if path.endswith("worst_freq_hz"):
            return
        if "agreement" in path and abs(a) < ROUNDOFF and abs(b) < ROUNDOFF:
            r = abs(a - b)
        else:
            r = rel(float(a), float(b), 0.0)
        if r > out["worst"]:
            out["worst"], out["where"] = r, f"{path}: {a} vs {b}"
    elif a != b:
        out["text"] = f"{path}: {a!r} vs {b!r}"


def cmp_json(pa, pb):
    out = {"worst": 0.0, "where": "", "text": None}
    walk(json.load(open(pa)), json.load(open(pb)), "", out)
    if out["text"]:
        return None, out["text"]
    return out["worst"], out["where"]


def cmp_text(pa, pb):
    ta, tb = open(pa).read(), open(pb).read()
    if ta == tb:
        return 0.0, ""
    if NUM.sub("#", ta) != NUM.sub("#", tb):
        for i, (x, y) in enumerate(zip(ta.splitlines(), tb.splitlines())):
            if NUM.sub("#", x) != NUM.sub("#", y):
                return None, f"line {i + 1}: text differs:\n    {x}\n    {y}"
        return None, "text differs"
    worst, where = 0.0, ""
    for i, (x, y) in enumerate(zip(ta.splitlines(), tb.splitlines())):
        for a, b in zip(NUM.findall(x), NUM.findall(y)):
            if a != b and abs(float(a)) < ROUNDOFF and abs(float(b)) < ROUNDOFF:
                r = abs(float(a) - float(b))
                if r > worst:
                    worst, where = r, f"line {i + 1}: {a} vs {b} (roundoff figures)"
            elif a != b:
                # Printed values: a change in the last printed digit is relative to its size.
                digits = len(re.sub(r"[^0-9]", "", a.split("e")[0].split("E")[0]).lstrip("0")) or 1
                r = rel(float(a), float(b), 0.0) / 10.0 ** (1 - digits)
                if r > worst:
                    worst, where = r, f"line {i + 1}: {a} vs {b}: {x.strip()[:100]}"
    return worst, where


def same_pixels(pa, pb):
    """Whether two PNG files decode to the same mode, size and pixels (None without Pillow)."""
    try:
        from PIL import Image
    except ImportError:
        return None
    with Image.open(pa) as a, Image.open(pb) as b:
        return a.mode == b.mode and a.size == b.size and a.tobytes() == b.tobytes()


def main():
    args = sys.argv[1:]
    tol = 1e-9
    if "--rel" in args:
        i = args.index("--rel")
        tol = float(args[i + 1])
        del args[i : i + 2]
    da, db = args
    files = sorted(set(os.listdir(da)) | set(os.listdir(db)))
    bad = 0
    for f in files:
        if f.endswith(".rrd"):
            continue
        pa, pb = os.path.join(da, f), os.path.join(db, f)
        if not (os.path.exists(pa) and os.path.exists(pb)):
            print(f"{f}: only in {'before' if os.path.exists(pa) else 'after'}")
            bad += 1
            continue
        if open(pa, "rb").read() == open(pb, "rb").read():
            continue
        if f.endswith(".csv"):
            worst, where = cmp_csv(pa, pb)
        elif f.endswith(".json"):
            worst, where = cmp_json(pa, pb)
        elif f.endswith(".md") or f.endswith(".txt"):
            worst, where = cmp_text(pa, pb)
        elif f.endswith(".png") and same_pixels(pa, pb) is not None:
            # An encoder's setting changes the file, not the image: the pixels are compared.
            if same_pixels(pa, pb):
                continue
            print(f"{f}: pixels differ")
            bad += 1
            continue
        else:
            print(f"{f}: bytes differ")
            bad += 1
            continue
        if worst is None or worst > tol:
            bad += 1
        print(f"{f}: {'DIFFERS ' + where if worst is None else f'{worst:.2e}  ({where})'}")
    print(f"{len(files)} files compared; {bad} beyond rel {tol:g}")
    sys.exit(1 if bad else 0)


main()
