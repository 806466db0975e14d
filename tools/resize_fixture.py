#!/usr/bin/env python3
"""Writes the antialiased-resize fixtures of vern-classify with Pillow.

Run by a developer, not by CI:

    python3 -m venv /tmp/pil && /tmp/pil/bin/pip install pillow numpy
    /tmp/pil/bin/python tools/resize_fixture.py vern-classify/tests/fixtures/resize

torchvision's `Resize(size, antialias=True)` on a PIL image is Pillow's
`Image.resize(size, Image.BILINEAR)`, which widens the triangle filter by the
shrink factor; this script writes what that call makes of a test pattern that
aliases badly under two-tap bilinear sampling. The pattern is a formula of the
pixel's coordinates, so the Rust test rebuilds the input and only the outputs
are committed:

    r = (37 x) xor (91 y), lowest 8 bits
    g = (x y) >> 3, lowest 8 bits
    b = 255 where (x // 2 + y // 3) is odd, else 0

Each case crops the pattern first (a tile is resized on its own) and then
resizes the crop to a square:

- `full_400x300_to_64.png`: the whole 400 x 300 pattern to 64 x 64;
- `crop_400x300_to_64.png`: the box (37, 21)-(389, 280) of it to 64 x 64;
- `photo_quadrant_to_224.png`: the top left quadrant (2000 x 1500) of a
  4000 x 3000 pattern, a phone photo's tile, to 224 x 224.
"""
import sys
from pathlib import Path

import numpy as np
from PIL import Image


def pattern(w, h):
    y, x = np.mgrid[0:h, 0:w].astype(np.int64)
    r = ((37 * x) ^ (91 * y)) & 255
    g = ((x * y) >> 3) & 255
    b = np.where(((x // 2 + y // 3) % 2) == 1, 255, 0)
    return Image.fromarray(np.stack([r, g, b], axis=-1).astype(np.uint8), "RGB")


def main(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    small = pattern(400, 300)
    cases = {
        "full_400x300_to_64.png": (small, (0, 0, 400, 300), 64),
        "crop_400x300_to_64.png": (small, (37, 21, 389, 280), 64),
        "photo_quadrant_to_224.png": (pattern(4000, 3000), (0, 0, 2000, 1500), 224),
    }
    for name, (image, box, size) in cases.items():
        image.crop(box).resize((size, size), Image.BILINEAR).save(out / name)
        print(out / name)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "vern-classify/tests/fixtures/resize")
