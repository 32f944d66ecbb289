# --- the mean local fraction phi-bar of the radical (power, Laguerre) tessellation, periodic ---
# The power diagram of disks (x, y, r) is the projection of the lower convex hull of the lifted
# points (x, y, x^2 + y^2 - r^2) (scipy's Qhull); periodic images within a margin of the box give
# the real disks their whole cells. A cell's area is the shoelace sum over its edges: the edge
# dual to the Delaunay edge (a, b) lies on the radical line at signed distance
# h_ab = (d^2 + r_a^2 - r_b^2) / 2d from a, between the power centres of the two triangles on
# either side. Plain Python + numpy + scipy, no granopack (YADE runs on Debian's python3).
import numpy
from scipy.spatial import ConvexHull


def power_cell_areas(x, y, r, edge, margin):
    """(N,) cell areas of disks (x, y, r) (each (N,)) in the periodic square [0, edge)^2; 0 for a
    disk hidden by its neighbours (an empty cell). Images within `margin` of the box are used."""
    x = numpy.mod(x, edge)
    y = numpy.mod(y, edge)
    px, py, pw, owner = [], [], [], []
    for dx in (0, -1, 1):  # the real disks first: indices 0 ... N - 1
        for dy in (0, -1, 1):
            ix, iy = x + dx * edge, y + dy * edge
            keep = (ix > -margin) & (ix < edge + margin) & (iy > -margin) & (iy < edge + margin)
            idx = numpy.flatnonzero(keep)
            px.append(ix[idx])
            py.append(iy[idx])
            pw.append(r[idx] ** 2)
            owner.append(idx)
    px, py, pw = numpy.concatenate(px), numpy.concatenate(py), numpy.concatenate(pw)
    lifted = numpy.column_stack([px, py, px * px + py * py - pw])
    hull = ConvexHull(lifted)
    tri = hull.simplices[hull.equations[:, 2] < 0]  # the lower hull: the regular triangulation
    a, b, c = tri[:, 0], tri[:, 1].copy(), tri[:, 2].copy()
    clockwise = (px[b] - px[a]) * (py[c] - py[a]) - (py[b] - py[a]) * (px[c] - px[a]) < 0
    b[clockwise], c[clockwise] = tri[clockwise, 2], tri[clockwise, 1]
    # power centres: 2 (p_b - p_a) . q = |p_b|^2 - |p_a|^2 - (w_b - w_a), the same for c
    bx, by, cx, cy = px[b] - px[a], py[b] - py[a], px[c] - px[a], py[c] - py[a]
    rb = bx * bx + by * by - (pw[b] - pw[a])
    rc = cx * cx + cy * cy - (pw[c] - pw[a])
    det = 2.0 * (bx * cy - by * cx)
    qx = px[a] + (rb * cy - rc * by) / det
    qy = py[a] + (bx * rc - cx * rb) / det
    area = numpy.zeros(px.size)
    for i, j in ((a, b), (b, c), (c, a)):  # the directed edges i -> j, the triangle on their left
        ex, ey = px[j] - px[i], py[j] - py[i]
        d = numpy.hypot(ex, ey)
        # signed distance of the power centre from the edge's midpoint along its left normal
        q = ((qx - 0.5 * (px[i] + px[j])) * -ey + (qy - 0.5 * (py[i] + py[j])) * ex) / d
        h_ij = (d * d + pw[i] - pw[j]) / (2.0 * d)
        area += numpy.bincount(i, 0.5 * h_ij * q, px.size) + numpy.bincount(j, 0.5 * (d - h_ij) * q, px.size)
    return area[: x.size]


def phi_mean(x, y, r, edge, margin):
    """phi-bar (the mean of pi r_i^2 / A_i over the non-empty cells) and the relative error of
    the cells' tiling of the box (0 up to rounding when the margin reaches every neighbour)."""
    area = power_cell_areas(x, y, r, edge, margin)
    full = area > 0
    return float(numpy.mean(numpy.pi * r[full] ** 2 / area[full])), abs(float(area.sum()) / edge ** 2 - 1.0)
