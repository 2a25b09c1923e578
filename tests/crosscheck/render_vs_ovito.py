#!/usr/bin/env python3
"""Cross-check of `superjam render` against OVITO (run by hand, not by `cargo test`).

For each of a few shapes (a superellipsoid with flat faces, one with sharp tips, an ellipsoid)
this script makes a packing with `superjam pack`, exports it with `--format xyz`, and draws a
slab of it seen down z twice:
  - superjam: `render --view z --boundary wrap --slab W`, whole particles whose centres lie in
    the slab; its `--json` output gives the projection (pixels per unit, where the box centre
    falls);
  - OVITO (the `ovito` Python module, Tachyon renderer): the same XYZ imported with the column
    mapping that makes the roundness OVITO's Superquadric Roundness, the same slab selected by a
    Slice modifier, an orthographic camera placed to give the same projection.
It compares the two silhouettes (pixels that are not background), leaving out the pixels of
superjam's box edges, and asserts that their intersection over union is above 0.97: a wrong
quaternion order, axis or roundness mapping moves every particle's outline and drops it below
that (the script also renders with the quaternion read in the wrong order, w x y z for x y z w,
and requires its IoU to be lower by more than 0.05; measured 0.79-0.91 against 0.99). It writes
a side-by-side picture of each pair (left superjam, right OVITO, bottom the disagreement) to look at.

Usage:  pip install ovito numpy pillow
        cargo build --release
        python3 tests/crosscheck/render_vs_ovito.py [--bin target/release/superjam] [--out DIR]
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np
from PIL import Image

COLUMNS = [
    "Particle Type",
    "Position.X", "Position.Y", "Position.Z",
    "Orientation.X", "Orientation.Y", "Orientation.Z", "Orientation.W",
    "Aspherical Shape.X", "Aspherical Shape.Y", "Aspherical Shape.Z",
    "Superquadric Roundness.Phi", "Superquadric Roundness.Theta",
]
SHAPES = [
    ("flat_faces", "1.5", "1,0.7,1.4"),
    ("sharp_tips", "0.6", "1,0.8,1.3"),
    ("ellipsoid", "1", "0.5,1,1.5"),
]
SIDE = 600
MIN_IOU = 0.97


def run(args):
    out = subprocess.run(args, check=True, capture_output=True, text=True)
    return out.stdout


def ovito_render(xyz, png, slab_width, ppu, center_px, swap_quaternion=False):
    from ovito.io import import_file
    from ovito.modifiers import SliceModifier
    from ovito.vis import TachyonRenderer, Viewport

    cols = list(COLUMNS)
    if swap_quaternion:  # the deliberate mistake: read (x, y, z, w) as (w, x, y, z)
        cols[4:8] = ["Orientation.W", "Orientation.X", "Orientation.Y", "Orientation.Z"]
    pipe = import_file(xyz, columns=cols)
    data = pipe.source.data
    length = data.cell[0, 0]
    data.cell.vis.enabled = False
    # Keep the particles whose centres lie within slab_width/2 of the plane z = L/2.
    pipe.modifiers.append(SliceModifier(distance=length / 2, normal=(0, 0, 1),
                                        slab_width=slab_width))
    kept = pipe.compute().particles.count
    pipe.add_to_scene()
    # Pixel (px, py) of superjam's picture is world (L/2 + (px - cx)/ppu, L/2 - (py - cy)/ppu).
    cx, cy = center_px
    mid = SIDE / 2
    cam = (length / 2 + (mid - cx) / ppu, length / 2 - (mid - cy) / ppu, 3 * length)
    vp = Viewport(type=Viewport.Type.Ortho, camera_pos=cam, camera_dir=(0, 0, -1),
                  fov=mid / ppu)
    vp.render_image(size=(SIDE, SIDE), filename=png, background=(1, 1, 1),
                    renderer=TachyonRenderer(ambient_occlusion=False, shadows=False,
                                             antialiasing=False))
    pipe.remove_from_scene()
    return kept


def masks(ours_png, ovito_png):
    a = np.asarray(Image.open(ours_png).convert("RGB")).astype(int)
    b = np.asarray(Image.open(ovito_png).convert("RGB")).astype(int)
    edges = np.all(a == [40, 40, 40], axis=2)  # superjam's box edges
    fa = np.any(a < 250, axis=2) & ~edges
    fb = np.any(b < 250, axis=2) & ~edges
    return a, b, fa, fb


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/superjam")
    ap.add_argument("--out", default="target/crosscheck-render")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    failed = False
    for name, p, axes in SHAPES:
        base = os.path.join(args.out, name)
        common = ["pack", "--p", p, "--axes", axes, "--n", "64", "--seed", "3",
                  "--cache", os.path.join(args.out, "cache")]
        run([args.bin, *common, "--out", base + ".json"])
        run([args.bin, *common, "--out", base + ".xyz", "--format", "xyz"])
        slab = float(max(map(float, axes.split(",")))) * 2.0
        stats = json.loads(run([args.bin, "render", base + ".json", "--out", base + ".superjam.png",
                                "--view", "z", "--boundary", "wrap", "--slab", str(slab),
                                "--size", f"{SIDE}x{SIDE}", "--json"]))
        ppu, center = stats["pixels_per_unit"], stats["center_px"]
        ious = {}
        for swapped in (False, True):
            png = base + (".ovito_swapped.png" if swapped else ".ovito.png")
            kept = ovito_render(base + ".xyz", png, slab, ppu, center, swapped)
            a, b, fa, fb = masks(base + ".superjam.png", png)
            ious[swapped] = (fa & fb).sum() / max((fa | fb).sum(), 1)
            if not swapped:
                diff = np.full_like(a, 255)
                diff[fa & ~fb] = [220, 0, 0]   # superjam only
                diff[fb & ~fa] = [0, 0, 220]   # OVITO only
                diff[fa & fb] = [200, 200, 200]
                row = np.concatenate([a, b], axis=1)
                pad = np.full_like(a, 255)
                img = np.concatenate([row, np.concatenate([diff, pad], axis=1)], axis=0)
                Image.fromarray(img.astype(np.uint8)).save(base + ".side_by_side.png")
        ok = ious[False] > MIN_IOU and ious[True] < ious[False] - 0.05
        failed |= not ok
        print(f"{name}: p = {p}, axes {axes}, {stats['images']} particles in the slab "
              f"(OVITO kept {kept}): IoU {ious[False]:.4f} (quaternion order swapped: "
              f"{ious[True]:.4f}) {'ok' if ok else 'FAILED'}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
