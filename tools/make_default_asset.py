#!/usr/bin/env python3
"""Generates assets/toy_figure.ply, the built-in default mesh (CC0, made for this project).

The figure is a small bear-like toy: body, head, snout, ears, arms, feet and a ring-shaped tail,
blended into ONE closed surface. Each part is a signed distance function (SDF); a smooth minimum
joins them, and marching tetrahedra on a Freudenthal grid extracts the zero level set. That
decomposition is a proper simplicial complex, so every edge of the result is shared by exactly two
triangles (watertight). The arms, ears and the tail ring make it non-convex and asymmetric (a
pose refiner should not face a symmetric default object). Normals are the SDF gradient; colours
are a smooth function of position.

Output: binary little-endian PLY in BOP style (mm; float x y z nx ny nz; uchar red green blue
alpha; faces as uchar-count int indices). Standard library only and deterministic:
    python3 tools/make_default_asset.py [output.ply]
"""

import math
import struct
import sys
from pathlib import Path

GRID_STEP = 3.6  # mm; sets the triangle count (about 10k triangles)
BLEND = 4.0  # mm; radius of the smooth minimum that fillets the joints between parts


# --- Vector helpers -----------------------------------------------------------------------------

def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a):
    return math.hypot(*a)


def rotate_x(p, angle):
    c, s = math.cos(angle), math.sin(angle)
    return (p[0], c * p[1] - s * p[2], s * p[1] + c * p[2])


def rotate_y(p, angle):
    c, s = math.cos(angle), math.sin(angle)
    return (c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2])


# --- Signed distance functions (negative inside; x right, y back, z up; mm) ----------------------

def ellipsoid(p, centre, radii):
    # Quilez's bound: exact on the surface, which is all marching tetrahedra needs.
    q = sub(p, centre)
    k0 = length((q[0] / radii[0], q[1] / radii[1], q[2] / radii[2]))
    k1 = length((q[0] / radii[0] ** 2, q[1] / radii[1] ** 2, q[2] / radii[2] ** 2))
    return k0 * (k0 - 1.0) / k1 if k1 > 0 else -min(radii)


def capsule(p, a, b, radius):
    ab, ap = sub(b, a), sub(p, a)
    t = max(0.0, min(1.0, dot(ap, ab) / dot(ab, ab)))
    return length(sub(ap, (ab[0] * t, ab[1] * t, ab[2] * t))) - radius


def torus_yz(p, centre, major, minor):
    # Ring in the y-z plane (its hole looks along x), tilted back by 0.5 rad.
    q = rotate_x(sub(p, centre), 0.5)
    return length((length((q[1], q[2])) - major, q[0])) - minor


def smooth_min(a, b, k=BLEND):
    h = max(k - abs(a - b), 0.0) / k
    return min(a, b) - h * h * k * 0.25


def figure_sdf(p):
    parts = (
        ellipsoid(p, (0.0, 0.0, -14.0), (25.0, 21.0, 28.0)),  # body
        ellipsoid(p, (0.0, -2.0, 26.0), (19.0, 18.0, 17.0)),  # head
        ellipsoid(p, (0.0, -18.0, 22.0), (8.5, 8.0, 7.0)),  # snout, facing -y
        ellipsoid(p, (0.0, -25.5, 24.0), (3.5, 3.0, 3.0)),  # nose
        # Ears differ on purpose: the left one stands up, the right one is tilted and smaller.
        ellipsoid(rotate_y(sub(p, (-13.0, 1.0, 41.0)), 0.35), (0, 0, 0), (6.5, 3.5, 8.0)),
        ellipsoid(rotate_y(sub(p, (15.0, 1.0, 38.0)), -0.9), (0, 0, 0), (5.5, 3.5, 7.0)),
        capsule(p, (-20.0, -6.0, 0.0), (-32.0, -14.0, -18.0), 6.0),  # left arm, hanging
        capsule(p, (20.0, -6.0, 2.0), (34.0, -12.0, 24.0), 5.5),  # right arm, raised
        ellipsoid(p, (-13.0, -8.0, -42.0), (9.0, 12.0, 6.0)),  # left foot
        ellipsoid(p, (13.0, -8.0, -42.0), (9.0, 12.0, 6.0)),  # right foot
        torus_yz(p, (0.0, 27.0, -20.0), 8.5, 3.6),  # tail ring: a through-hole
    )
    d = parts[0]
    for part in parts[1:]:
        d = smooth_min(d, part)
    return d


def gradient(p, eps=1e-3):
    gx = figure_sdf((p[0] + eps, p[1], p[2])) - figure_sdf((p[0] - eps, p[1], p[2]))
    gy = figure_sdf((p[0], p[1] + eps, p[2])) - figure_sdf((p[0], p[1] - eps, p[2]))
    gz = figure_sdf((p[0], p[1], p[2] + eps)) - figure_sdf((p[0], p[1], p[2] - eps))
    n = length((gx, gy, gz))
    return (gx / n, gy / n, gz / n) if n > 0 else (0.0, 0.0, 1.0)


def colour(p):
    # Smooth, and different on every side, so texture-free renders still reveal the pose.
    r = 0.60 + 0.30 * math.sin(0.050 * p[0] + 0.4)
    g = 0.45 + 0.25 * math.sin(0.045 * p[2] + 1.3)
    b = 0.35 + 0.25 * math.cos(0.060 * p[1] - 0.020 * p[2])
    return tuple(max(0, min(255, round(255 * c))) for c in (r, g, b))


# --- Marching tetrahedra ------------------------------------------------------------------------

# The six tetrahedra of a cube that share its main diagonal (corner 0 to corner 7): one per
# ordering of the axes. Corner index bits: x = 1, y = 2, z = 4.
TETRAHEDRA = []
for axes in ((1, 2, 4), (1, 4, 2), (2, 1, 4), (2, 4, 1), (4, 1, 2), (4, 2, 1)):
    TETRAHEDRA.append((0, axes[0], axes[0] + axes[1], 7))


def extract_surface(step):
    lo, hi = (-45.0, -40.0, -56.0), (45.0, 42.0, 56.0)
    dims = [int(math.ceil((hi[k] - lo[k]) / step)) + 1 for k in range(3)]
    nx, ny, nz = dims

    def grid_point(i, j, k):
        return (lo[0] + i * step, lo[1] + j * step, lo[2] + k * step)

    values = {}
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                values[(i, j, k)] = figure_sdf(grid_point(i, j, k))

    positions, vertex_of_edge, triangles = [], {}, []

    def edge_vertex(a, b):
        key = (a, b) if a < b else (b, a)
        if key not in vertex_of_edge:
            va, vb = values[a], values[b]
            t = va / (va - vb)
            pa, pb = grid_point(*a), grid_point(*b)
            vertex_of_edge[key] = len(positions)
            positions.append(tuple(pa[c] + t * (pb[c] - pa[c]) for c in range(3)))
        return vertex_of_edge[key]

    def emit(tri, inside, outside):
        # Orient counter-clockwise seen from outside: the normal points from inside corners out.
        p0, p1, p2 = (positions[v] for v in tri)
        normal = cross(sub(p1, p0), sub(p2, p0))
        mean_in = [sum(grid_point(*c)[d] for c in inside) / len(inside) for d in range(3)]
        mean_out = [sum(grid_point(*c)[d] for c in outside) / len(outside) for d in range(3)]
        if dot(normal, sub(mean_out, mean_in)) < 0:
            tri = (tri[0], tri[2], tri[1])
        triangles.append(tri)

    def polygonise(tet):
        inside = [v for v in tet if values[v] < 0]
        outside = [v for v in tet if values[v] >= 0]
        if len(inside) in (1, 3):  # one corner cut off: a triangle
            lone, rest = (inside[0], outside) if len(inside) == 1 else (outside[0], inside)
            emit(tuple(edge_vertex(lone, o) for o in rest), inside, outside)
        elif len(inside) == 2:  # the quad a-c, a-d, b-d, b-c, split along its own diagonal
            (a, b), (c, d) = inside, outside
            q = (edge_vertex(a, c), edge_vertex(a, d), edge_vertex(b, d), edge_vertex(b, c))
            emit((q[0], q[1], q[2]), inside, outside)
            emit((q[0], q[2], q[3]), inside, outside)

    for k in range(nz - 1):
        for j in range(ny - 1):
            for i in range(nx - 1):
                corners = [(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)]
                signs = [values[c] < 0 for c in corners]
                if all(signs) or not any(signs):
                    continue
                for tet in TETRAHEDRA:
                    polygonise([corners[c] for c in tet])
    return positions, triangles


def write_ply(path, positions, normals, colours, triangles):
    header = "\n".join([
        "ply",
        "format binary_little_endian 1.0",
        "comment posefree toy_figure, generated by tools/make_default_asset.py (CC0)",
        f"element vertex {len(positions)}",
        "property float x", "property float y", "property float z",
        "property float nx", "property float ny", "property float nz",
        "property uchar red", "property uchar green", "property uchar blue", "property uchar alpha",
        f"element face {len(triangles)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]) + "\n"
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        for p, n, c in zip(positions, normals, colours):
            f.write(struct.pack("<6f4B", *p, *n, *c, 255))
        for t in triangles:
            f.write(struct.pack("<B3i", 3, *t))


def main():
    default = Path(__file__).resolve().parent.parent / "assets" / "toy_figure.ply"
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    positions, triangles = extract_surface(GRID_STEP)
    normals = [gradient(p) for p in positions]
    colours = [colour(p) for p in positions]
    out.parent.mkdir(parents=True, exist_ok=True)
    write_ply(out, positions, normals, colours, triangles)
    print(f"wrote {out}: {len(positions)} vertices, {len(triangles)} triangles, "
          f"{out.stat().st_size} bytes")


if __name__ == "__main__":
    main()
