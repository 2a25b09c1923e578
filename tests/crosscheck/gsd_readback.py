"""Reads superjam's GSD export back with the reference `gsd` Python package and compares it with
the packing file it was written from.

Not part of the test suite (run by hand; `tests/export_gsd.rs` checks the bytes with its own
reader). It shares no code with superjam: the file is parsed by `gsd.fl` (the C file layer) and
`gsd.hoomd` (the HOOMD schema reader), the expected values come from the packing JSON.

    pip install gsd numpy
    superjam pack --p 1.5 --axes 1,1,1 --n 64 --seed 1 --out /tmp/x.json
    superjam pack --p 1.5 --axes 1,1,1 --n 64 --seed 1 --out /tmp/x.gsd --format gsd
    python tests/crosscheck/gsd_readback.py /tmp/x [...]      # reads STEM.json and STEM.gsd

Asserts, per file (and prints the largest differences):
- the file layer: GSD 2.x, schema `hoomd` 1.4, application `superjam <version>` naming the
  packing's engine version, one frame holding exactly the nine chunks superjam writes, with the
  HOOMD types (uint64 step, uint8 dimensions, float32 box/position/orientation, uint32 N/typeid);
- step 0, dimensions 3, box (L, L, L, 0, 0, 0) = float32(box_length), N = n, types ["SE"],
  typeid 0;
- positions: the centres wrapped into [-L/2, L/2), to float32 precision (|difference| modulo L
  at most one float32 ulp of L/2), all inside [-L/2, L/2);
- orientations: the normalised quat_wxyz (w, x, y, z) to float32 precision (<= 1.2e-7);
- type_shapes: for p = 1 exactly {"type": "Ellipsoid", "a", "b", "c"} = the semi-axes; otherwise
  a ConvexPolyhedron with rounding_radius 0 whose 4q(2q-1)+2 vertices (q = 12) lie on
  |x/a|^2p + |y/b|^2p + |z/c|^2p = 1 (to 1e-12) and reach +-a, +-b, +-c along the axes.
"""
import json
import sys

import gsd
import gsd.fl
import gsd.hoomd
import numpy as np

CHUNKS = {
    "configuration/step": np.uint64,
    "configuration/dimensions": np.uint8,
    "configuration/box": np.float32,
    "particles/N": np.uint32,
    "particles/types": np.int8,
    "particles/typeid": np.uint32,
    "particles/position": np.float32,
    "particles/orientation": np.float32,
    "particles/type_shapes": np.int8,
}
Q = 12


def check(stem):
    packing = json.load(open(stem + ".json"))
    n, L = packing["n"], packing["box_length"]
    p, axes = packing["shape"]["p"], np.array(packing["shape"]["axes"], float)

    with gsd.fl.open(stem + ".gsd", "r") as f:
        assert f.gsd_version[0] == 2, f.gsd_version
        assert f.schema == "hoomd" and tuple(f.schema_version) == (1, 4), f.schema_version
        assert f.application == "superjam " + packing["engine_version"], f.application
        assert f.nframes == 1
        names = sorted(f.find_matching_chunk_names(""))
        assert names == sorted(CHUNKS), names
        for name, dtype in CHUNKS.items():
            assert f.read_chunk(0, name).dtype == dtype, name

    with gsd.hoomd.open(stem + ".gsd", "r") as t:
        assert len(t) == 1
        fr = t[0]
    assert fr.configuration.step == 0 and fr.configuration.dimensions == 3
    Lf = np.float32(L)
    assert np.array_equal(fr.configuration.box, np.array([Lf, Lf, Lf, 0, 0, 0], np.float32))
    assert fr.particles.N == n
    assert fr.particles.types == ["SE"]
    assert np.array_equal(fr.particles.typeid, np.zeros(n, np.uint32))

    centers = np.array([s["center"] for s in packing["particles"]], float)
    wrapped = centers - L * np.floor(centers / L) - L / 2
    pos = fr.particles.position.astype(float)
    d = pos - wrapped
    d -= L * np.round(d / L)
    half = float(Lf) / 2
    ulp = float(np.spacing(np.float32(half)))
    assert np.abs(d).max() <= ulp, (np.abs(d).max(), ulp)
    assert (pos >= -half).all() and (pos < half).all()

    quats = np.array([s["quat_wxyz"] for s in packing["particles"]], float)
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    dq = np.abs(fr.particles.orientation.astype(float) - quats).max()
    assert dq <= 1.2e-7, dq

    (shape,) = fr.particles.type_shapes
    if p == 1.0:
        assert shape == {"type": "Ellipsoid", "a": axes[0], "b": axes[1], "c": axes[2]}, shape
        shape_note = "Ellipsoid a, b, c = semi-axes exactly"
    else:
        assert shape["type"] == "ConvexPolyhedron" and shape["rounding_radius"] == 0
        assert set(shape) == {"type", "rounding_radius", "vertices"}
        v = np.array(shape["vertices"], float)
        assert v.shape == (4 * Q * (2 * Q - 1) + 2, 3), v.shape
        f = (np.abs(v / axes) ** (2 * p)).sum(axis=1)
        assert np.abs(f - 1).max() < 1e-12, np.abs(f - 1).max()
        assert np.allclose(np.abs(v).max(axis=0), axes, rtol=0, atol=1e-15)
        shape_note = f"ConvexPolyhedron, {len(v)} vertices, max |f - 1| = {np.abs(f - 1).max():.1e}"
    print(
        f"{stem}.gsd: N = {n}, p = {p}, axes = {axes.tolist()}, box L = {L} (float32 {float(Lf)}); "
        f"max |position - wrapped centre| = {np.abs(d).max():.2e} (float32 ulp at L/2: {ulp:.2e}), "
        f"max |orientation - unit quat_wxyz| = {dq:.2e}; {shape_note}: OK"
    )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for stem in sys.argv[1:]:
        check(stem)
