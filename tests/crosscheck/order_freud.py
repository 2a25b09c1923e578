"""Independent order parameters of superjam packing files with freud (freud-analysis on PyPI).

For each packing file given: the nematic S2 of the characteristic body axis (freud.order.Nematic;
the shortest axis for beta < 1, else the longest, as superjam's `nematic_axis`) and the
Steinhardt bond-orientational Q6 averaged over particles with 12 nearest neighbours
(freud.order.Steinhardt), which tells a crystal (FCC ~0.57, BCC ~0.51) from a fluid (~0.2-0.3
at N = 400). Shares no code with superjam.

    python tests/crosscheck/order_freud.py PACKING.json [...]
"""
import json
import sys

import freud
import numpy as np


def rotate(q, v):
    w, x, y, z = q
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    return r @ v


def main(paths):
    for path in paths:
        p = json.load(open(path))
        axes = np.array(p["shape"]["axes"])
        a, b, c = sorted(axes)
        beta = a * c / (b * b)
        k = int(np.argmin(axes)) if beta < 1 else int(np.argmax(axes))
        u = np.zeros(3)
        u[k] = 1.0
        qs = [np.array(s["quat_wxyz"], float) / np.linalg.norm(s["quat_wxyz"]) for s in p["particles"]]
        dirs = np.array([rotate(q, u) for q in qs])
        L = p["box_length"]
        box = freud.box.Box.cube(L)
        pos = np.array([s["center"] for s in p["particles"]])
        pos = box.wrap(pos - L / 2)
        nem = freud.order.Nematic()
        nem.compute(dirs.astype(np.float32))
        st = freud.order.Steinhardt(6)
        st.compute((box, pos), {"num_neighbors": 12})
        print(json.dumps({"file": path, "s2": float(nem.order), "q6": float(np.mean(st.particle_order))}))


if __name__ == "__main__":
    main(sys.argv[1:])
