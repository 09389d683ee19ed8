"""Solids of any shape on the lattice of a case: boxes, polygons (2D) and closed meshes (3D).

Pure numpy, used at build time only. A solid is a region with an ``inside(points)`` test; the scene
fills the lattice sites inside it with wall and dummy particles by their distance from the *fluid
side* — the lattice sites that lie inside no solid (the tank of ``Scene.add_tank`` counts as one):

* wall: a site within 1.5 lattice steps of a fluid-side site — on the triangular
  lattice the first ring (distance a), on the square one the face and diagonal neighbours (D, √2 D),
  so no fluid particle has a dummy among its nearest neighbours (a hole in the wall);
* dummy: a site within that distance plus the largest influence radius, so that a wall particle
  sees a full neighbourhood (its number density and Laplacian match a flat wall's);
* deeper sites stay empty.

Distances are measured to the union of all solids' fluid side, so where two solids meet (an obstacle
on the floor, a baffle on a wall) the buried faces turn dummy and the joints have no gaps.
"""

import itertools
import math
import os

import numpy as np


class GeometryError(ValueError):
    """A geometry that cannot be built; the message says what to change."""


# ----------------------------------------------------------------------------- neighbour search


def nearest(queries, points, radius):
    """Distance from each query to the nearest of ``points`` and its index, for those within
    ``radius`` (inf and -1 beyond): a cell hash of side ``radius`` (or more), numpy only."""
    q = np.asarray(queries, float)
    pts = np.asarray(points, float)
    dist = np.full(len(q), np.inf)
    index = np.full(len(q), -1, np.int64)
    if len(q) == 0 or len(pts) == 0:
        return dist, index
    dim = q.shape[1]
    origin = np.minimum(pts.min(0), q.min(0)) - radius
    extent = float((np.maximum(pts.max(0), q.max(0)) - origin).max())
    cell = max(radius, extent / 2**20)  # cells no smaller: their keys must fit in 64 bits
    pc = np.floor((pts - origin) / cell).astype(np.int64) + 1
    qc = np.floor((q - origin) / cell).astype(np.int64) + 1
    size = np.maximum(pc.max(0), qc.max(0)) + 2

    def key(c):
        k = np.zeros(len(c), np.int64)
        for a in range(dim):
            k = k * size[a] + c[:, a]
        return k

    order = np.argsort(key(pc), kind="stable")
    sorted_keys = key(pc)[order]
    for offset in itertools.product((-1, 0, 1), repeat=dim):
        k = key(qc + np.array(offset))
        start = np.searchsorted(sorted_keys, k, "left")
        end = np.searchsorted(sorted_keys, k, "right")
        for j in range(int((end - start).max())):
            sel = np.nonzero(start + j < end)[0]
            cand = order[start[sel] + j]
            d = np.linalg.norm(q[sel] - pts[cand], axis=1)
            better = d < dist[sel]
            dist[sel[better]] = d[better]
            index[sel[better]] = cand[better]
    far = dist > radius
    dist[far], index[far] = np.inf, -1
    return dist, index


def layer_kinds(sites, solid, wall_depth, support_depth):
    """For lattice ``sites`` (N, d) and their ``solid`` mask: 1 (wall), 2 (dummy) or 0 (empty: a fluid-
    side site, or one deeper than ``support_depth``) by the distance to the nearest fluid-side site."""
    kinds = np.zeros(len(sites), np.int32)
    d, _ = nearest(sites[solid], sites[~solid], support_depth)
    k = np.where(d <= wall_depth, 1, np.where(d <= support_depth, 2, 0))
    kinds[np.nonzero(solid)[0]] = k
    return kinds


# ----------------------------------------------------------------------------- solids


class Box:
    """The closed box [lo, hi]: an obstacle."""

    def __init__(self, lo, hi):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        if self.lo.shape != self.hi.shape or not (self.hi > self.lo).all():
            raise GeometryError(f"solid box lo={self.lo.tolist()}, hi={self.hi.tolist()}: give lo < hi on every axis")
        self.eps = 1e-9 * float(np.max(self.hi - self.lo))

    def inside(self, x):
        return ((x >= self.lo - self.eps) & (x <= self.hi + self.eps)).all(axis=1)

    def bounds(self):
        return self.lo, self.hi

    fluid_inside = False


class TankRegion:
    """Everything outside the inner box of ``Scene.add_tank`` (below its top if the tank is open)."""

    def __init__(self, lo, hi, open_top):
        self.lo, self.hi, self.open_top = np.asarray(lo, float), np.asarray(hi, float), bool(open_top)

    def inside(self, x):
        out = ((x < self.lo) | (x > self.hi)).any(axis=1)
        if self.open_top:
            out &= x[:, 1] <= self.hi[1]
        return out

    def bounds(self):
        return self.lo, self.hi

    fluid_inside = True


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(points):
    """Signed area of a closed polygon (> 0: counter-clockwise)."""
    p = np.asarray(points, float)
    return 0.5 * float(_cross(p, np.roll(p, -1, axis=0)).sum())


def winding_2d(x, points):
    """Winding number of the closed polygon ``points`` about each of ``x`` (0 outside, ±1 inside)."""
    p = np.asarray(points, float)
    w = np.zeros(len(x))
    chunk = max(1, 2_000_000 // len(p))
    for start in range(0, len(x), chunk):
        a = p[None, :, :] - x[start : start + chunk, None, :]
        b = np.roll(a, -1, axis=1)
        w[start : start + len(a)] = np.arctan2(_cross(a, b), (a * b).sum(-1)).sum(1) / (2 * math.pi)
    return w


def crossings(points, closed):
    """Index pairs (i, j) of non-adjacent edges of the polyline that meet (touch or cross)."""
    p = np.asarray(points, float)
    a = p if closed else p[:-1]
    b = np.roll(p, -1, axis=0) if closed else p[1:]
    m = len(a)
    i, j = np.triu_indices(m, k=2)
    keep = ~(closed & (i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    tol = 1e-12 * scale * scale

    def orient(u, v, w):
        o = _cross(v - u, w - u)
        return np.where(np.abs(o) <= tol, 0.0, np.sign(o))

    o1, o2 = orient(a[i], b[i], a[j]), orient(a[i], b[i], b[j])
    o3, o4 = orient(a[j], b[j], a[i]), orient(a[j], b[j], b[i])
    proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    lo_i, hi_i = np.minimum(a[i], b[i]), np.maximum(a[i], b[i])
    lo_j, hi_j = np.minimum(a[j], b[j]), np.maximum(a[j], b[j])
    boxes = ((lo_i <= hi_j) & (lo_j <= hi_i)).all(axis=1)
    hit = np.where(collinear, boxes, proper)
    return list(zip(i[hit].tolist(), j[hit].tolist()))


def check_polyline(points, closed, what):
    """Raise GeometryError for a polyline that cannot bound a solid: too few points, a repeated point,
    zero area, or edges that cross."""
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < (3 if closed else 2) or not np.isfinite(p).all():
        raise GeometryError(f"{what}: give {'3' if closed else '2'} or more (x, y) points in m")
    step = np.linalg.norm(np.diff(np.vstack([p, p[:1]]) if closed else p, axis=0), axis=1)
    if (step == 0).any():
        k = int(np.argmax(step == 0))
        raise GeometryError(f"{what}: point {(k + 1) % len(p) + 1} repeats point {k + 1}: remove it")
    hits = crossings(p, closed)
    if hits:
        i, j = hits[0]
        raise GeometryError(
            f"{what} crosses itself (edge {i + 1}, from point {i + 1}, meets edge {j + 1}): "
            "reorder the points so that the outline does not cross"
        )
    if closed and abs(signed_area(p)) < 1e-12 * float(np.ptp(p, axis=0).max()) ** 2:
        raise GeometryError(f"{what}: the points enclose no area: give a polygon, not a line")
    return p


class Polygon:
    """A wall of any outline in 2D, the fluid on the left of the direction of travel.

    Closed: counter-clockwise = a tank (fluid inside, the solid outside), clockwise = an obstacle.
    Open: a wall band on the right of the polyline, ending square with the first and last edges (the
    top of an open tank's sides); the band reaches ``thickness`` into the solid."""

    def __init__(self, points, closed=True, thickness=1.0):
        self.points = check_polyline(points, closed, "wall polygon")
        self.closed = bool(closed)
        self.thickness = float(thickness)
        self.fluid_inside = self.closed and signed_area(self.points) > 0

    def inside(self, x):
        if self.closed:
            enclosed = np.abs(winding_2d(x, self.points)) > 0.5
            return ~enclosed if self.fluid_inside else enclosed
        return self._right_band(x)

    def _right_band(self, x):
        a, b = self.points[:-1], self.points[1:]
        n = len(a)
        dist = np.empty((len(x), n))
        param = np.empty((len(x), n))
        for k in range(n):
            e = b[k] - a[k]
            param[:, k] = ((x - a[k]) @ e) / (e @ e)
            foot = a[k] + np.clip(param[:, k], 0.0, 1.0)[:, None] * e
            dist[:, k] = np.linalg.norm(x - foot, axis=1)
        k = np.argmin(dist, axis=1)
        t = param[np.arange(len(x)), k]
        unit = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
        side = _cross(unit[k], x - a[k])
        # nearest to a vertex between two edges: the side of the mean of their normals (pseudo-normal)
        at_start = (t <= 0) & (k > 0)
        at_end = (t >= 1) & (k < n - 1)
        for mask, prev, vertex in ((at_start, k - 1, a[k]), (at_end, k, b[k])):
            nxt = np.minimum(prev + 1, n - 1)
            r = x - vertex
            side = np.where(mask, _cross(unit[prev], r) + _cross(unit[nxt], r), side)
        beyond = ((k == 0) & (t < 0)) | ((k == n - 1) & (t > 1))  # the chain's ends are cut square
        return ~beyond & (side < 0) & (dist.min(axis=1) <= 3 * self.thickness)

    def bounds(self):
        return self.points.min(0), self.points.max(0)


# ----------------------------------------------------------------------------- meshes (3D)


def read_mesh(path):
    """Vertices (n, 3) and triangles (m, 3) of an STL/OBJ/... file (meshio); quads split in two."""
    if not os.path.isfile(path):
        raise GeometryError(f"mesh file '{path}' not found: give the path of an STL or OBJ file")
    import meshio

    try:
        mesh = meshio.read(path)
    except Exception as e:  # noqa: BLE001 - meshio raises many kinds
        raise GeometryError(
            f"mesh file '{path}' could not be read ({type(e).__name__}: {e}): give an STL or OBJ file"
        ) from None
    tris = []
    for block in mesh.cells:
        c = np.asarray(block.data)
        if block.type == "triangle":
            tris.append(c)
        elif block.type == "quad":
            tris += [c[:, [0, 1, 2]], c[:, [0, 2, 3]]]
    pts = np.asarray(mesh.points, float)
    if not tris or pts.ndim != 2 or pts.shape[1] != 3:
        raise GeometryError(f"mesh file '{path}' has no triangles or quads in 3D: give a surface mesh")
    tris = np.concatenate(tris).astype(np.int64)
    # STL stores each triangle's corners separately: merge coincident vertices
    scale = float(np.ptp(pts, axis=0).max()) or 1.0
    _, first, inverse = np.unique(np.round(pts / (1e-9 * scale)), axis=0, return_index=True, return_inverse=True)
    tris = inverse.reshape(-1)[tris]
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    return pts[first], tris


def check_closed(vertices, triangles, path):
    """Raise GeometryError unless every edge is shared by exactly two triangles, once each way (a
    closed, consistently oriented surface: watertight)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    undirected, counts = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    if (counts != 2).any():
        bad = undirected[counts != 2]
        where = np.round(vertices[bad[0]].mean(0), 4).tolist()
        raise GeometryError(
            f"mesh '{path}' is not closed: {len(bad)} edges do not belong to exactly two faces (first near "
            f"{where}): close the surface (make it watertight)"
        )
    _, directed = np.unique(e, axis=0, return_counts=True)
    if (directed != 1).any():
        raise GeometryError(f"mesh '{path}': its faces are not oriented consistently: orient all normals one way")


def winding_3d(x, vertices, triangles):
    """Generalised winding number of a closed triangle mesh about each of ``x`` (0 outside, ±1 inside):
    the solid angles of the triangles (van Oosterom & Strackee 1983) over 4π."""
    v = vertices[triangles]  # (m, 3, 3)
    w = np.zeros(len(x))
    chunk = max(1, 1_000_000 // len(v))
    for s in range(0, len(x), chunk):
        r = v[None, :, :, :] - x[s : s + chunk, None, None, :]  # (c, m, 3, 3)
        a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        la, lb, lc = (np.linalg.norm(u, axis=-1) for u in (a, b, c))
        det = (a * np.cross(b, c)).sum(-1)
        den = la * lb * lc + (a * b).sum(-1) * lc + (a * c).sum(-1) * lb + (b * c).sum(-1) * la
        w[s : s + chunk] = 2 * np.arctan2(det, den).sum(1) / (4 * math.pi)
    return w


class Mesh:
    """A closed surface from a file: an obstacle (fluid outside) or, with ``fluid_inside``, a tank."""

    def __init__(self, path, fluid_inside=False):
        self.path = path
        self.vertices, self.triangles = read_mesh(path)
        check_closed(self.vertices, self.triangles, path)
        self.fluid_inside = bool(fluid_inside)

    def inside(self, x):
        enclosed = np.abs(winding_3d(x, self.vertices, self.triangles)) > 0.5
        return ~enclosed if self.fluid_inside else enclosed

    def bounds(self):
        return self.vertices.min(0), self.vertices.max(0)


# ----------------------------------------------------------------------------- filling and merging

FLUID_KIND, WALL_KIND, DUMMY_KIND = 0, 1, 2  # as core/particles.py


def merge(pos, vel, kind, sites, solid, own, zone, wall_depth, support_depth, merge_distance):
    """Particles (pos, vel, kind) with the solids of one window of lattice ``sites`` merged in.

    ``solid``: the sites inside any solid (the tank's included); ``own``: the sites inside the solids
    whose particles this adds (not the tank's, which ``add_tank`` places); ``zone``: a function of
    positions, True where the window reaches far enough for the distances to be right. New sites
    within ``merge_distance`` of an existing particle are not added (the two solids share it); an
    existing wall particle whose site is now buried turns dummy; fluid inside a solid of its own, or
    within ``merge_distance`` of a solid particle, is removed. Returns the new arrays and the counts
    (walls added, dummies added, fluid removed)."""
    site_kind = layer_kinds(sites, solid, wall_depth, support_depth)
    kind = kind.copy()
    is_solid = kind != FLUID_KIND
    check = np.nonzero(is_solid & zone(pos))[0]
    _, at = nearest(pos[check], sites, merge_distance)
    found = at >= 0
    buried = found & (kind[check] == WALL_KIND) & (site_kind[np.maximum(at, 0)] != WALL_KIND)
    kind[check[buried]] = DUMMY_KIND
    add = own & (site_kind > 0)
    taken, _ = nearest(sites[add], pos[is_solid], merge_distance)
    new = np.nonzero(add)[0][~np.isfinite(taken)]
    pos = np.concatenate([pos, sites[new]])
    vel = np.concatenate([vel, np.zeros_like(sites[new])])
    kind = np.concatenate([kind, site_kind[new].astype(kind.dtype)])
    fluid = np.nonzero(kind == FLUID_KIND)[0]
    near, _ = nearest(pos[fluid], pos[kind != FLUID_KIND], merge_distance)
    _, at = nearest(pos[fluid], sites, merge_distance)
    inside = ((at >= 0) & own[np.maximum(at, 0)]) | np.isfinite(near)
    keep = np.ones(len(pos), bool)
    keep[fluid[inside]] = False
    added = site_kind[new]
    return pos[keep], vel[keep], kind[keep], (int((added == 1).sum()), int((added == 2).sum()), int(inside.sum()))


def place(particles, sites_in, regions, own_regions, lo, hi, wall_depth, support_depth, step, merge_distance):
    """:func:`merge` over the window of lattice sites (``sites_in(lo, hi)``) around the box [lo, hi]:
    particles within ``support_depth + step`` of it may change, so the window reaches a support depth
    further (the distances to the fluid side must be whole there)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    reach = support_depth + step
    sites = sites_in(lo - reach - support_depth - step, hi + reach + support_depth + step)
    solid = np.zeros(len(sites), bool)
    own = np.zeros(len(sites), bool)
    for region in regions:
        inside = region.inside(sites)
        solid |= inside
        if any(region is r for r in own_regions):
            own |= inside

    def zone(x):
        return ((x >= lo - reach) & (x <= hi + reach)).all(axis=1)

    pos, vel, kind = particles
    return merge(pos, vel, kind, sites, solid, own & zone(sites), zone, wall_depth, support_depth, merge_distance)


def clear(points, regions, solid_positions, merge_distance):
    """Mask of ``points`` inside none of ``regions`` and farther than ``merge_distance`` from every
    solid particle: where fluid may go."""
    keep = np.ones(len(points), bool)
    for region in regions:
        keep &= ~region.inside(points)
    near, _ = nearest(points, solid_positions, merge_distance)
    return keep & ~np.isfinite(near)


def outside(solid, tanks, eps):
    """A corner of ``solid``'s bounding box (shrunk by ``eps``) that lies in the walls of one of
    ``tanks`` (regions whose fluid is inside), or None."""
    lo, hi = (np.asarray(b, float) for b in solid.bounds())
    corners = np.array(np.meshgrid(*zip(lo + eps, hi - eps), indexing="ij")).reshape(len(lo), -1).T
    for tank in tanks:
        out = tank.inside(corners)
        if out.any():
            return corners[out][0]
    return None
