#!/usr/bin/env python3
"""The PNG images of two output folders compared by their decoded pixels (mode, size and every
byte of every pixel), not their file bytes: a change of PNG encoder settings keeps the pixels and
changes the files. Prints the count of identical images and the total file sizes; exit 1 when
any image differs or the two folders hold different PNG names.

    python3 tools/compare_png.py /work/base6/paper /tmp/new_paper
"""
import os
import sys

try:
    from PIL import Image
except ImportError:
    sys.exit("compare_png.py needs Pillow (pip install pillow)")


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = sys.argv[1], sys.argv[2]
    na = sorted(n for n in os.listdir(a) if n.endswith(".png"))
    nb = sorted(n for n in os.listdir(b) if n.endswith(".png"))
    bad = 0
    for n in sorted(set(na) ^ set(nb)):
        print(f"{n}: only in {'the first' if n in na else 'the second'} folder")
        bad += 1
    size_a = size_b = pixels = 0
    for n in sorted(set(na) & set(nb)):
        pa, pb = os.path.join(a, n), os.path.join(b, n)
        ia, ib = Image.open(pa), Image.open(pb)
        if (ia.mode, ia.size) != (ib.mode, ib.size) or ia.tobytes() != ib.tobytes():
            print(f"{n}: pixels differ ({ia.mode} {ia.size} vs {ib.mode} {ib.size})")
            bad += 1
        pixels += ia.size[0] * ia.size[1]
        size_a += os.path.getsize(pa)
        size_b += os.path.getsize(pb)
    same = len(set(na) & set(nb)) - (bad - len(set(na) ^ set(nb)))
    print(f"{same} of {len(set(na) | set(nb))} PNGs with identical pixels ({pixels} pixels compared)")
    if size_a:
        print(f"file bytes: {size_a} -> {size_b} ({size_b / size_a:.2f}x)")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
