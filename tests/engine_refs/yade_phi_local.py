# YADE script: yade -n -x script.py (YADE 2023.02a)
# Lubachevsky-Stillinger growth of 10000 disks in a periodic square box, rendered by granopack
# from validated parameters (granopack.engines.GrowthParameters). Lengths are in the unit of the
# radii; time in tau = sqrt(m_S / k_n) (m_S: mass of a small disk, k_n: small-small stiffness).
#
#   species (radius: count)  43.0: 3333, 29.0: 6667
#   target mean local fraction phi-bar 0.742 (within 0.001; box sized for phi = 0.7791)
#   box edge L               6889.066334443649
#   friction mu              0.5
#   local damping eta        0.3 (Cundall's non-viscous damping)
#   growth                   20000 steps of 0.1 tau, from 0.001 of the final radii
#   overlap tolerance        0.001 r_S = 0.029, checked every 100 steps, at most 100000 steps
#   seed                     0

import atexit
import math
import os
import random
import shutil
import sys

from yade import O, utils
from yade.minieigenHP import Matrix3
from yade.wrapper import (
    Bo1_Sphere_Aabb, ForceResetter, FrictMat, Ig2_Sphere_Sphere_ScGeom, InsertionSortCollider,
    InteractionLoop, Ip2_FrictMat_FrictMat_FrictPhys, Law2_ScGeom_FrictPhys_CundallStrack,
    LinearDragEngine, NewtonIntegrator, PyRunner,
)

# YADE 2023.02a makes /tmp/yade-XXXXXX (whatever TMPDIR says) and leaves it behind: remove it
# at any exit of this script, a failing one included.
atexit.register(shutil.rmtree, os.path.dirname(O.tmpFilename()), True)

# --- setup: units with m_S = 1 and k_n(S, S) = 1, so that tau = 1 --------------------------
COUNTS = (3333, 6667)
RADII = (43.0, 29.0)
MASSES = (3.259953257616139, 1.0)  # in units of m_S: spheres, 4/3 pi r^3 rho
DRAG_NU = (0.0012065992446468265, 0.0005488101485927425)  # LinearDragEngine nu at the final radii
L = 6889.066334443649
H = 344.0  # periodic in z too: the disks sit in the plane z = H / 2
SEED = 0
GROWTH_STEPS = 20000
S0 = 0.001
TOLERANCE = 0.029  # length units: 0.001 r_S
R_SMALL = 29.0
CHECK_EVERY = 100
RELAX_STEPS = 100000
THERMO_EVERY = 1000
DUMP_EVERY = 0
PHI_LOCAL = 0.742  # the target of the growth: phi-bar of the Laguerre cells
PHI_LOCAL_TOLERANCE = 0.001
CORRECTIONS = 4
STRIDE = 0.75  # of the predicted steps left, between two measurements of phi-bar
COARSE = 0.29  # the first relaxation's overlap limit: 0.01 r_S
CELL_MARGIN = 284.26265337774595  # periodic images within this of the box complete every cell


def report(text):
    print(text, flush=True)


O.periodic = True
O.cell.hSize = Matrix3(L, 0, 0, 0, L, 0, 0, 0, H)
O.dt = 0.1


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

# --- particles: random insertion at the final size (final masses), exact counts per species
# (created tiny and grown by radius alone, YADE's spheres explode and the run hangs) ---------
material = O.materials.append(
    FrictMat(young=0.034482758620689655, poisson=0.2857142857142857, frictionAngle=0.4636476090008061, density=9.788528215090533e-06)
)
rng = random.Random(SEED)
SPECIES = []
for k, (count, radius) in enumerate(zip(COUNTS, RADII)):
    for _ in range(count):
        x, y = L * rng.random(), L * rng.random()
        body = utils.sphere((x, y, 0.5 * H), radius=radius, material=material)
        body.state.blockedDOFs = "zXY"  # in-plane motion, rotation about z only
        O.bodies.append(body)
        SPECIES.append(k)

# --- contacts: normal spring k_n = 2 E r_i r_j / (r_i + r_j), tangential spring 2/7 k_n with
# Coulomb friction mu, no contact damping; Cundall's local damping (NewtonIntegrator's: each
# component of a body's acceleration scaled by 1 - eta sign(a (v + dt a / 2))) takes the energy out.
# The collider does not see radius growth (bounds refresh only when bodies move): bounds are
# enlarged by 1 / scale, so they always have the final size, plus a Verlet distance.
bounds = Bo1_Sphere_Aabb(aabbEnlargeFactor=1.0 / S0)
drags = []
O.engines = [
    ForceResetter(),
    InsertionSortCollider([bounds], verletDist=8.7, targetInterv=-1),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom()],
        [Ip2_FrictMat_FrictMat_FrictPhys()],
        [Law2_ScGeom_FrictPhys_CundallStrack()],
    ),
    *drags,
    NewtonIntegrator(damping=0.3, gravity=(0, 0, 0)),
    PyRunner(command="step()", iterPeriod=1),
]


def max_overlap():
    """Largest r_i + r_j - d_ij over every pair the collider knows, from current positions."""
    cell = O.cell.hSize
    worst = 0.0
    for contact in O.interactions.all(onlyReal=False):
        a, b = O.bodies[contact.id1], O.bodies[contact.id2]
        d = (b.state.pos + cell * contact.cellDist - a.state.pos).norm()
        worst = max(worst, a.shape.radius + b.shape.radius - d)
    return worst


def area_fraction():
    return math.pi * sum(b.shape.radius ** 2 for b in O.bodies) / (L * L)


def write_dump(name, step, scale=1.0):
    """The packing after `step` in LAMMPS dump format, sorted by id, full precision, in [0, L).

    With `scale` (the radii's current fraction of the final ones), centres and box are divided by
    it and the final radii written: the same packing at the final size, every phi_i unchanged."""
    edge = L / scale
    lines = [
        "ITEM: TIMESTEP", "%d" % step, "ITEM: NUMBER OF ATOMS", "%d" % len(O.bodies),
        "ITEM: BOX BOUNDS pp pp pp", "0 %.17g" % edge, "0 %.17g" % edge, "-0.5 0.5",
        "ITEM: ATOMS id type x y z radius",
    ]
    for body, k in zip(O.bodies, SPECIES):
        pos = body.state.pos
        x, y = (pos[0] / scale) % edge, (pos[1] / scale) % edge
        x, y = (0.0 if x >= edge else x), (0.0 if y >= edge else y)
        radius = body.shape.radius if scale == 1.0 else RADII[k]
        lines.append("%d %d %.17g %.17g %.17g %.17g" % (body.id + 1, k + 1, x, y, pos[2] - 0.5 * H, radius))
    with open(name, "a" if name == "traj.dump" else "w") as out:
        out.write("\n".join(lines) + "\n")


# limit: the relaxation stops below this overlap (length units at the final radii)
state = {"scale": S0, "phase": "growth", "overlap": None, "failed": None, "next_check": 1, "phi_mean": None,
         "limit": COARSE}


def set_scale(scale):
    """Radii (and the stiffness of existing contacts) to `scale` of the final ones; bounds and drag follow."""
    utils.growParticles(scale / state["scale"], updateMass=False)
    state["scale"] = scale
    bounds.aabbEnlargeFactor = max(1.0, 1.0 / scale)
    for k, drag in enumerate(drags):
        drag.nu = DRAG_NU[k] / scale  # drag -6 pi nu r v stays -eta m_k v / tau


def measure_phi_mean():
    """phi-bar of the current packing (Laguerre cells, periodic), or an error if the cells do not tile the box."""
    x = numpy.array([b.state.pos[0] for b in O.bodies])
    y = numpy.array([b.state.pos[1] for b in O.bodies])
    r = numpy.array([b.shape.radius for b in O.bodies])
    margin = CELL_MARGIN
    value, tiling = phi_mean(x, y, r, L, margin)
    while tiling > 1e-9 and margin < L:  # a disk's neighbours further away than the margin: widen it
        margin *= 2.0
        value, tiling = phi_mean(x, y, r, L, margin)
    if tiling > 1e-9:
        state["failed"] = "the Laguerre cells do not tile the box (relative error %.3g) at step %d" % (tiling, O.iter)
        O.pause()
    return value


def exploded():
    """A numerical explosion makes YADE hang without an error: catch it while it is early."""
    energy = utils.kineticEnergy()
    if not math.isfinite(energy) or energy > 1e6 * len(O.bodies) * R_SMALL ** 2:
        state["failed"] = "kinetic energy %r: numerical explosion at step %d" % (energy, O.iter)
        O.pause()
        return True
    return False

# --- growth: every radius linear in time, from S0 of its final value to the final value at
# step GROWTH_STEPS (growParticles scales radii and the stiffness of existing contacts) ------
# The growth stops when phi-bar reaches PHI_LOCAL: it is measured at steps chosen so that each
# interval covers STRIDE of the steps that phi-bar ~ scale^2 (exact while the disks do not move)
# predicts are left, some 15 measurements, and the growth stops within one step of the target.
def step():
    n = O.iter + 1  # this runner is the last engine of step n
    if state["phase"] == "growth":
        set_scale(S0 + (1.0 - S0) * min(n, GROWTH_STEPS) / GROWTH_STEPS)
        if DUMP_EVERY and n % DUMP_EVERY == 0:
            write_dump("traj.dump", n)
        if n % THERMO_EVERY == 0:
            report("step %d scale %.6g phi %.10g ke %.6g" % (n, state["scale"], area_fraction(), utils.kineticEnergy()))
        exploded()  # every step: one C++ loop, and the next collider pass would hang on NaN
        if n >= state["next_check"] and not state["failed"]:
            state["phi_mean"] = measure_phi_mean()
            if state["phi_mean"] >= PHI_LOCAL:
                O.pause()
            else:
                s = state["scale"]
                half = int(STRIDE * (s * math.sqrt(PHI_LOCAL / state["phi_mean"]) - s) / (1.0 - S0) * GROWTH_STEPS)
                state["next_check"] = min(n + max(half, 1), GROWTH_STEPS)
    elif n % CHECK_EVERY == 0 and not exploded():
        state["overlap"] = max_overlap()
        if n % THERMO_EVERY == 0:
            report("step %d max_overlap_rs %.10g ke %.6g" % (n, state["overlap"] / (R_SMALL * state["scale"]),
                                                            utils.kineticEnergy()))
        if state["overlap"] < state["limit"] * state["scale"]:
            O.pause()


def run(steps):
    """O.run, and the script's ERROR line and exit code 3 if a runner failed."""
    O.run(steps, True)  # O.run must be followed by O.wait() under yade -x (else exit 134)
    if state["failed"]:
        report("ERROR: " + state["failed"])
        sys.exit(3)


utils.growParticles(S0, updateMass=False)  # shrink (masses stay final), then grow
if DUMP_EVERY:
    write_dump("traj.dump", 0)  # as LAMMPS's dump, the trajectory starts at step 0
run(GROWTH_STEPS)
GROWN = O.iter
if state["phi_mean"] < PHI_LOCAL:
    report("ERROR: the growth ended at phi=%.10g with phi_mean=%.10g, below the target %.10g"
           % (area_fraction(), state["phi_mean"], PHI_LOCAL))
    sys.exit(3)
report("GRANOPACK growth steps=%d phi=%.17g phi_mean=%.17g max_overlap_rs=%.10g"
       % (O.iter, area_fraction(), state["phi_mean"], max_overlap() / (R_SMALL * state["scale"])))

# --- relaxation at the final radii, until the largest overlap is below the tolerance ------
# first to COARSE, where phi-bar is measured and corrected if it is off the target by more than
# PHI_LOCAL_TOLERANCE / 2 (every radius grows by sqrt(target / phi-bar) at fixed centres), then to
# the tolerance; then, while phi-bar is off the target by more than PHI_LOCAL_TOLERANCE, corrected
# and relaxed again (a correction of a packing at rest can jam it: friction holds the overlaps)
state["phase"] = "relax"
corrections = 0
while True:
    run(RELAX_STEPS)
    final_overlap = max_overlap()
    reached = final_overlap < state["limit"] * state["scale"]
    state["phi_mean"] = measure_phi_mean()
    if state["failed"]:
        report("ERROR: " + state["failed"])
        sys.exit(3)
    report("GRANOPACK measured corrections=%d phi=%.17g phi_mean=%.17g max_overlap_rs=%.10g"
           % (corrections, area_fraction(), state["phi_mean"], final_overlap / (R_SMALL * state["scale"])))
    off = abs(state["phi_mean"] - PHI_LOCAL)
    coarse = state["limit"] > TOLERANCE  # the first stage goes on to the tolerance whatever it reached
    state["limit"] = TOLERANCE
    if not coarse and (not reached or off <= PHI_LOCAL_TOLERANCE):
        break
    if corrections >= CORRECTIONS:
        report("ERROR: phi_mean=%.10g is still off the target %.10g by more than %g after %d corrections"
               % (state["phi_mean"], PHI_LOCAL, PHI_LOCAL_TOLERANCE, CORRECTIONS))
        sys.exit(3)
    if off > 0.5 * PHI_LOCAL_TOLERANCE:
        set_scale(state["scale"] * math.sqrt(PHI_LOCAL / state["phi_mean"]))
        corrections += 1
converged = final_overlap < TOLERANCE * state["scale"]
report("GRANOPACK relax steps=%d max_overlap_rs=%.10g converged=%d corrections=%d phi_mean=%.17g"
       % (O.iter - GROWN, final_overlap / (R_SMALL * state["scale"]), converged, corrections, state["phi_mean"]))

# --- output: the final packing in LAMMPS dump format -------------------------------------
write_dump("final.dump", O.iter, state["scale"])
report("GRANOPACK done steps=%d n=%d phi=%.17g" % (O.iter, len(O.bodies), area_fraction()))
