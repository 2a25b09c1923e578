"""Open a superjam export in OVITO with the right particle shapes, in one step.

OVITO's extended-XYZ reader maps the `pos`, `orientation` and `aspherical_shape` columns of
`superjam pack --format xyz` to its standard properties by name, but no column name in the
`Properties=` header maps to `Superquadric Roundness` (checked with OVITO 3.17.2:
`superquadric_roundness` and other spellings become user properties; the name
`Superquadric Roundness` itself maps, but with every column written into its first component),
so a plain import shows ellipsoids. This module maps the columns explicitly. GSD files
(`--format gsd`) need no help: OVITO reads their shapes from `particles/type_shapes`; this
module opens them too, for the same render.

From Python (the `ovito` module from PyPI: `pip install ovito`):

    import sys; sys.path.insert(0, "contrib/ovito")
    from superjam_import import import_superjam
    pipeline = import_superjam("packing.xyz")      # an ovito.pipeline.Pipeline
    data = pipeline.compute()                       # data.particles["Superquadric Roundness"]

From the command line (prints what was imported; renders a PNG with OVITO's Tachyon renderer,
which needs a Vulkan loader, e.g. `apt install libvulkan1 mesa-vulkan-drivers` without a GPU):

    python contrib/ovito/superjam_import.py packing.xyz [out.png]
    ovitos contrib/ovito/superjam_import.py packing.gsd [out.png]

In the OVITO desktop program, either edit the column mapping of the imported file (file source
panel, "Edit column mapping": the last two columns are `Superquadric Roundness` Phi and Theta),
or, where your OVITO edition offers Python script modifiers, add one and load this file: its
`modify` function turns the imported `superquadric_roundness` user property into OVITO's
`Superquadric Roundness`.
"""
import sys

from ovito.io import import_file

# The Properties= header that `superjam pack --format xyz` writes, and the OVITO property
# component of each of its 13 columns (superjam's Rust constant `OVITO_COLUMNS`).
SUPERJAM_PROPERTIES = (
    "species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:superquadric_roundness:R:2"
)
COLUMNS = [
    "Particle Type",
    "Position.X",
    "Position.Y",
    "Position.Z",
    "Orientation.X",
    "Orientation.Y",
    "Orientation.Z",
    "Orientation.W",
    "Aspherical Shape.X",
    "Aspherical Shape.Y",
    "Aspherical Shape.Z",
    "Superquadric Roundness.Phi",
    "Superquadric Roundness.Theta",
]
USER_PROPERTY = "superquadric_roundness"


def is_superjam_xyz(path):
    """True if the file is an extended XYZ file with superjam's column layout."""
    with open(path, "rb") as f:
        f.readline()
        comment = f.readline().decode("utf-8", "replace")
    return ("Properties=" + SUPERJAM_PROPERTIES) in comment.split()


def import_superjam(path):
    """An OVITO pipeline of a superjam export: an XYZ file with its columns mapped to OVITO's
    Position, Orientation, Aspherical Shape and Superquadric Roundness, any other file (GSD)
    imported as OVITO reads it."""
    path = str(path)
    if path.lower().endswith((".xyz", ".extxyz")):
        if not is_superjam_xyz(path):
            raise ValueError(
                f"{path}: not a superjam XYZ file (its second line has no "
                f"Properties={SUPERJAM_PROPERTIES})"
            )
        return import_file(path, columns=COLUMNS)
    return import_file(path)


def modify(frame, data):
    """Python script modifier: the user property `superquadric_roundness` of a plain import
    becomes OVITO's standard `Superquadric Roundness` (Phi, Theta)."""
    if USER_PROPERTY in data.particles:
        values = data.particles[USER_PROPERTY][...].copy()
        particles = data.particles_
        particles.create_property("Superquadric Roundness", data=values)
        del particles[USER_PROPERTY]


def render(pipeline, png, size=(800, 800)):
    """Renders the pipeline's particles and cell to a PNG (perspective view, Tachyon)."""
    from ovito.vis import TachyonRenderer, Viewport

    pipeline.add_to_scene()
    try:
        vp = Viewport(type=Viewport.Type.Perspective, camera_dir=(-1.0, -0.7, -0.6))
        vp.zoom_all(size=size)
        vp.render_image(size=size, filename=str(png), renderer=TachyonRenderer())
    finally:
        pipeline.remove_from_scene()


def describe(data):
    """One line per particle property: its name and the range of each component."""
    lines = [f"{data.particles.count} particles"]
    for name in data.particles.keys():
        v = data.particles[name][...]
        if v.dtype.kind == "f":
            lo, hi = v.min(axis=0), v.max(axis=0)
            lines.append(f"  {name}: min {lo.tolist()} max {hi.tolist()}")
        else:
            lines.append(f"  {name}")
    for t in data.particles.particle_types.types:
        lines.append(f"  type {t.name}: shape {t.shape.name}")
    return "\n".join(lines)


def main(argv):
    if len(argv) not in (2, 3):
        print(__doc__)
        print("usage: superjam_import.py PACKING.xyz|PACKING.gsd [OUT.png]", file=sys.stderr)
        return 2
    pipeline = import_superjam(argv[1])
    print(describe(pipeline.compute()))
    if len(argv) == 3:
        render(pipeline, argv[2])
        print(f"wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
