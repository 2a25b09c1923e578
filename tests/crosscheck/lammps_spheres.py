"""Independent cross-check of Protocol 1 for monodisperse frictionless spheres, run in LAMMPS.

Not part of the test suite (the project and its tests are Rust); it made the fixture
`data/reference/lammps_spheres.csv` that `tests/literature.rs` compares our sphere packings
with (N = 400, seeds 1–30: `... 1 30 400`; N = 1600, seeds 1–4: `... 1 4 1600`). It shares no code with superjam: its own random start (numpy), LAMMPS's neighbour lists,
pair potential and conjugate-gradient minimiser, and its own bisection.

The protocol is the paper's (section 2.2) in its plainest form:
- an overlap-free random start at phi = 0.30 (random sequential insertion, unit diameter);
- affine compression by dphi = 1e-3; after each step CG (`min_style cg`, line search
  `forcezero`) to a force two-norm of 1e-14, restarted while the energy still falls;
- U/N < U_tol = 1e-10: unjammed, compress on; U/N > 2 U_tol: back to the last unjammed packing
  and halve dphi; U_tol < U/N < 2 U_tol: the jammed packing.
The pair energy is U = k (sigma - r)^2 for r < sigma with k = 2 (`pair_style harmonic/cut`),
the small-overlap limit of superjam's (1 - eta^2)^2 / 2 with eta = r / sigma.

Output: one CSV row per seed (seed, n, phi, U/N, force norm, contacts and rattlers after the
iterative removal of particles with fewer than 4 contacts, the excess N_c - (3N' - 2), the force
balance <|sum_j f_ij|> / <|f_ij|> over non-rattlers, minimisations, wall seconds).

Setup (PyPI only):
    python3 -m venv /tmp/lmp && /tmp/lmp/bin/pip install lammps mpich numpy
    LD_LIBRARY_PATH=/tmp/lmp/lib /tmp/lmp/bin/python tests/crosscheck/lammps_spheres.py 1 30 400
(LAMMPS 2025.7.22 from PyPI; its wheel needs mpich's libmpi.so.12 on the library path.)
"""
import sys
import time

import numpy as np
from lammps import lammps

U_TOL = 1e-10
PHI0 = 0.30
DPHI = 1e-3
FTOL = 1e-14
VOL1 = np.pi / 6.0
FIELDS = ("seed,n,phi,u_per_particle,fnorm,n_contacts,n_rattlers,excess,force_balance,"
          "minimisations,wall_s")


def jam(seed, n):
    box = lambda phi: (n * VOL1 / phi) ** (1.0 / 3.0)
    rng = np.random.default_rng(seed)
    l0 = box(PHI0)
    pos = np.zeros((n, 3))
    k = 0
    while k < n:
        c = rng.random(3) * l0
        if k:
            d = pos[:k] - c
            d -= l0 * np.round(d / l0)
            if np.min(np.einsum("ij,ij->i", d, d)) < 1.0:
                continue
        pos[k] = c
        k += 1

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    setup = f"""units lj
atom_style atomic
atom_modify map array sort 0 0
boundary p p p
region b block 0 {l0} 0 {l0} 0 {l0}
create_box 1 b
mass 1 1.0
pair_style harmonic/cut
pair_coeff 1 1 2.0 1.0
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
thermo_style custom step pe fnorm
min_style cg
min_modify line forcezero"""
    for c in setup.splitlines():
        lmp.command(c)
    for c in pos:
        lmp.command(f"create_atoms 1 single {c[0]} {c[1]} {c[2]} units box")
    lmp.command("run 0")

    def resize(length, remap):
        lmp.command(f"change_box all x final 0 {length} y final 0 {length} z final 0 {length}"
                    + (" remap" if remap else "") + " units box")

    def minimise():
        u = f = None
        for attempt in range(200):
            lmp.command(f"minimize 0.0 {FTOL} 200000 2000000")
            u, f = lmp.get_thermo("pe"), lmp.get_thermo("fnorm")  # pe is per particle (lj)
            if f < FTOL or u == 0.0:
                break
            lmp.command("run 0")  # stopped on the line search: go on while the energy falls
            if lmp.get_thermo("pe") >= u * (1 - 1e-12) and attempt > 3:
                break
        return u, f

    t0 = time.time()
    phi, step, nmin = PHI0, DPHI, 0
    last = (phi, lmp.numpy.extract_atom("x")[:n].copy())
    while step >= 1e-12:
        trial = phi + step
        resize(box(trial), True)
        u, f = minimise()
        nmin += 1
        if u < U_TOL:
            phi = trial
            last = (phi, lmp.numpy.extract_atom("x")[:n].copy())
        elif u < 2 * U_TOL:
            phi = trial
            break
        else:
            resize(box(last[0]), False)
            lmp.numpy.extract_atom("x")[:n] = last[1]
            lmp.command("run 0")
            step *= 0.5
    x = lmp.numpy.extract_atom("x")[:n].copy()
    nc, nr, balance = network(x, box(phi))
    nprime = n - nr
    return (seed, n, f"{phi:.6f}", f"{u:.6e}", f"{f:.3e}", nc, nr, nc - (3 * nprime - 2),
            f"{balance:.3e}", nmin, f"{time.time() - t0:.1f}")


def network(x, length):
    """Contacts (r < 1) after iterative rattler removal, rattlers, and the force balance."""
    n = len(x)
    d = x[:, None, :] - x[None, :, :]
    d -= length * np.round(d / length)
    r = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    iu = np.triu_indices(n, 1)
    over = r[iu] < 1.0
    pairs = np.stack([iu[0][over], iu[1][over]], 1)
    alive = np.ones(n, bool)
    while True:
        keep = alive[pairs[:, 0]] & alive[pairs[:, 1]]
        count = np.bincount(pairs[keep].ravel(), minlength=n)
        drop = alive & (count < 4)
        if not drop.any():
            break
        alive &= ~drop
    p = pairs[alive[pairs[:, 0]] & alive[pairs[:, 1]]]
    rr = r[p[:, 0], p[:, 1]]
    fmag = 4.0 * (1.0 - rr)  # -dU/dr of U = 2 (1 - r)^2
    fvec = (fmag / rr)[:, None] * d[p[:, 0], p[:, 1]]
    net = np.zeros((n, 3))
    np.add.at(net, p[:, 0], fvec)
    np.add.at(net, p[:, 1], -fvec)
    balance = np.linalg.norm(net[alive], axis=1).mean() / fmag.mean()
    return len(p), int(n - alive.sum()), balance


if __name__ == "__main__":
    first, count = int(sys.argv[1]), int(sys.argv[2])
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 400
    print(FIELDS, flush=True)
    for seed in range(first, first + count):
        print(",".join(map(str, jam(seed, n))), flush=True)
