"""Opens superjam's XYZ and GSD exports in OVITO (the `ovito` Python module) and compares what
OVITO imports with the packing file they were written from; optionally renders both.

Not part of the test suite (run by hand). Shares no code with superjam except the import helper
under test, contrib/ovito/superjam_import.py; the expected values come from the packing JSON.

    pip install ovito numpy     # rendering also needs a Vulkan loader, e.g. on Debian/Ubuntu
                                # apt install libvulkan1 mesa-vulkan-drivers (software, no GPU)
    for f in json xyz gsd; do
        superjam pack --p 1.5 --axes 1,1,1 --n 64 --seed 1 --out /tmp/x.$f --format $f
    done
    python tests/crosscheck/ovito_formats.py [--render DIR] /tmp/x [...]   # STEM.{json,xyz,gsd}

Asserts, per stem:
- XYZ, plain `import_file`: Position, Orientation and Aspherical Shape are mapped by name, but
  the roundness column arrives as the user property `superquadric_roundness`, not as OVITO's
  `Superquadric Roundness` (why the helper exists; fails if a future OVITO maps it by itself);
- XYZ through `import_superjam`: N particles; Position = the centres wrapped into [0, L)^3,
  in float64 to 1 ulp (the file holds them exactly; OVITO's parser rounds a few of them 1 ulp
  off); Orientation = the normalised quat_wxyz as (x, y, z, w) and Aspherical Shape
  = the semi-axes, to float32 precision; Superquadric Roundness = (1/p, 1/p) in float32; the
  cell is L^3 at the origin, periodic;
- XYZ through a plain import plus the helper's `modify` as a Python script modifier: the same
  Superquadric Roundness;
- GSD, plain `import_file`: N particles; Position = the centres wrapped into [-L/2, L/2) to
  float32 precision (modulo L); Orientation as above; the cell is float32(L)^3 at -L/2; for
  p = 1 Aspherical Shape = the semi-axes, for p != 1 the particle type's shape is a mesh (the
  convex hull OVITO builds from the ConvexPolyhedron) whose vertices are all 1106 polyhedron
  vertices, on the surface to float32 precision, and whose volume is below the body's
  8abc Gamma(1 + 1/2p)^3 / Gamma(1 + 3/2p) by less than 2 %;
- with --render DIR: DIR/STEM_xyz.png and DIR/STEM_gsd.png (Tachyon renderer), to look at.
"""
import json
import math
import os
import sys

import numpy as np
from ovito.io import import_file

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "contrib", "ovito"))
import superjam_import  # noqa: E402

Q = 12
F32 = 1.2e-7  # float32 rounding of numbers of order 1, with margin


def load(stem):
    packing = json.load(open(stem + ".json"))
    L = packing["box_length"]
    p = packing["shape"]["p"]
    axes = np.array(packing["shape"]["axes"], float)
    centers = np.array([s["center"] for s in packing["particles"]], float)
    quats = np.array([s["quat_wxyz"] for s in packing["particles"]], float)
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    # Python's float % is the exact wrap into [0, L) (superjam's wrap differs only by a rounding
    # guard that cannot fire for these values)
    wrapped = np.array([[x % L for x in c] for c in centers])
    return packing, L, p, axes, wrapped, quats


def xyzw(quats):
    return quats[:, [1, 2, 3, 0]]


def check_xyz(stem, render_dir):
    packing, L, p, axes, wrapped, quats = load(stem)
    n = packing["n"]
    plain = import_file(stem + ".xyz").compute()
    keys = set(plain.particles.keys())
    assert {"Position", "Orientation", "Aspherical Shape"} <= keys, keys
    assert "Superquadric Roundness" not in keys and "superquadric_roundness" in keys, keys

    pipeline = superjam_import.import_superjam(stem + ".xyz")
    d = pipeline.compute()
    assert d.particles.count == n
    pos = d.particles["Position"][...]
    # OVITO's number parser is not correctly rounded: a few values come back 1 ulp off the
    # shortest round-trip text in the file (which is the exact f64)
    ulps = np.abs(pos - wrapped) / np.spacing(wrapped)
    assert pos.dtype == np.float64 and ulps.max() <= 1, ulps.max()
    dq = np.abs(d.particles["Orientation"][...] - xyzw(quats)).max()
    assert dq <= F32, dq
    shape = d.particles["Aspherical Shape"][...]
    assert np.array_equal(shape, np.tile(axes.astype(np.float32), (n, 1)))
    rnd = d.particles["Superquadric Roundness"][...]
    assert np.array_equal(rnd, np.full((n, 2), np.float32(1 / p))), rnd[:2]
    cell = d.cell[...]
    assert np.allclose(cell[:, :3], L * np.eye(3), rtol=0, atol=0) and not cell[:, 3].any()
    assert all(d.cell.pbc)

    fixed = import_file(stem + ".xyz")
    fixed.modifiers.append(superjam_import.modify)
    rnd2 = fixed.compute().particles["Superquadric Roundness"][...]
    assert np.array_equal(rnd2, rnd)
    if render_dir:
        superjam_import.render(pipeline, os.path.join(render_dir, os.path.basename(stem) + "_xyz.png"))
    return (f"XYZ: positions to <= 1 ulp ({int((ulps > 0).sum())} of {ulps.size} 1 ulp off), "
            f"max |orientation diff| {dq:.1e}, roundness {rnd[0].tolist()}")


def mesh_volume(v, faces):
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


def check_gsd(stem, render_dir):
    packing, L, p, axes, wrapped, quats = load(stem)
    n = packing["n"]
    pipeline = superjam_import.import_superjam(stem + ".gsd")
    d = pipeline.compute()
    assert d.particles.count == n
    Lf = float(np.float32(L))
    pos = d.particles["Position"][...].astype(float)
    diff = pos - (wrapped - L / 2)
    diff -= L * np.round(diff / L)
    dp = np.abs(diff).max()
    assert dp <= float(np.spacing(np.float32(Lf / 2))), dp
    dq = np.abs(d.particles["Orientation"][...] - xyzw(quats)).max()
    assert dq <= F32, dq
    cell = d.cell[...]
    assert np.allclose(cell[:, :3], Lf * np.eye(3), rtol=1e-7, atol=0), cell
    assert np.allclose(cell[:, 3], -Lf / 2, rtol=1e-7, atol=0), cell

    (ptype,) = d.particles.particle_types.types
    assert ptype.name == "SE"
    if p == 1.0:
        shape = d.particles["Aspherical Shape"][...]
        assert np.array_equal(shape, np.tile(axes.astype(np.float32), (n, 1)))
        note = "Ellipsoid -> Aspherical Shape = semi-axes"
    else:
        assert ptype.shape.name == "Mesh", ptype.shape
        v = np.asarray(ptype.mesh.get_vertices(), float)
        faces = np.asarray(ptype.mesh.get_faces())
        assert len(v) == 4 * Q * (2 * Q - 1) + 2, len(v)
        f = (np.abs(v / axes) ** (2 * p)).sum(axis=1)
        assert np.abs(f - 1).max() < 1e-5, np.abs(f - 1).max()
        k = 1 / (2 * p)
        exact = 8 * axes.prod() * math.gamma(1 + k) ** 3 / math.gamma(1 + 3 * k)
        rel = abs(mesh_volume(v, faces)) / exact - 1
        assert -0.02 < rel < 0, rel
        note = (f"ConvexPolyhedron -> mesh of {len(v)} vertices, {len(faces)} faces, "
                f"volume {rel:+.2%} of the body's")
    if render_dir:
        superjam_import.render(pipeline, os.path.join(render_dir, os.path.basename(stem) + "_gsd.png"))
    return f"GSD: max |position diff| {dp:.1e}, max |orientation diff| {dq:.1e}, {note}"


def main(argv):
    render_dir = None
    if argv[:1] == ["--render"]:
        render_dir, argv = argv[1], argv[2:]
        os.makedirs(render_dir, exist_ok=True)
    if not argv:
        sys.exit(__doc__)
    for stem in argv:
        print(f"{stem}: {check_xyz(stem, render_dir)}; {check_gsd(stem, render_dir)}: OK")


if __name__ == "__main__":
    main(sys.argv[1:])
