# YADE script: yade -n -x script.py (YADE 2023.02a)
# Lubachevsky-Stillinger growth of 1000 spheres in a periodic cubic box (3D), rendered by
# granopack from validated parameters (granopack.engines.GrowthParameters). Lengths are in the
# unit of the radii; time in tau = sqrt(m_S / k_n) (m_S: mass of a small sphere, k_n:
# small-small stiffness).
#
#   species (radius: count)  43.0: 333, 29.0: 667
#   target volume fraction   0.6
#   box edge L               668.2440732179925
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
COUNTS = (333, 667)
RADII = (43.0, 29.0)
MASSES = (3.259953257616139, 1.0)  # in units of m_S: spheres, 4/3 pi r^3 rho
DRAG_NU = (0.0012065992446468265, 0.0005488101485927425)  # LinearDragEngine nu at the final radii
L = 668.2440732179925
H = L  # a periodic cube
SEED = 0
GROWTH_STEPS = 20000
S0 = 0.001
TOLERANCE = 0.029  # length units: 0.001 r_S
R_SMALL = 29.0
CHECK_EVERY = 100
RELAX_STEPS = 100000
THERMO_EVERY = 1000
DUMP_EVERY = 0


def report(text):
    print(text, flush=True)


O.periodic = True
O.cell.hSize = Matrix3(L, 0, 0, 0, L, 0, 0, 0, H)
O.dt = 0.1

# --- particles: random insertion at the final size (final masses), exact counts per species
# (created tiny and grown by radius alone, YADE's spheres explode and the run hangs) ---------
material = O.materials.append(
    FrictMat(young=0.034482758620689655, poisson=0.2857142857142857, frictionAngle=0.4636476090008061, density=9.788528215090533e-06)
)
rng = random.Random(SEED)
SPECIES = []
for k, (count, radius) in enumerate(zip(COUNTS, RADII)):
    for _ in range(count):
        x, y, z = L * rng.random(), L * rng.random(), L * rng.random()
        body = utils.sphere((x, y, z), radius=radius, material=material)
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
    """The volume fraction (3D)."""
    return 4.0 * math.pi * sum(b.shape.radius ** 3 for b in O.bodies) / (3.0 * L * L * L)


def write_dump(name, step, scale=1.0):
    """The packing after `step` in LAMMPS dump format, sorted by id, full precision, in [0, L).

    With `scale` (the radii's current fraction of the final ones), centres and box are divided by
    it and the final radii written: the same packing at the final size, every phi_i unchanged."""
    edge = L / scale
    lines = [
        "ITEM: TIMESTEP", "%d" % step, "ITEM: NUMBER OF ATOMS", "%d" % len(O.bodies),
        "ITEM: BOX BOUNDS pp pp pp", "0 %.17g" % edge, "0 %.17g" % edge, "0 %.17g" % edge,
        "ITEM: ATOMS id type x y z radius",
    ]
    for body, k in zip(O.bodies, SPECIES):
        pos = body.state.pos
        x, y, z = ((pos[axis] / scale) % edge for axis in range(3))
        x, y, z = (0.0 if x >= edge else x), (0.0 if y >= edge else y), (0.0 if z >= edge else z)
        radius = body.shape.radius if scale == 1.0 else RADII[k]
        lines.append("%d %d %.17g %.17g %.17g %.17g" % (body.id + 1, k + 1, x, y, z, radius))
    with open(name, "a" if name == "traj.dump" else "w") as out:
        out.write("\n".join(lines) + "\n")


# limit: the relaxation stops below this overlap (length units at the final radii)
state = {"scale": S0, "phase": "growth", "overlap": None, "failed": None, "next_check": 1, "phi_mean": None,
         "limit": TOLERANCE}


def set_scale(scale):
    """Radii (and the stiffness of existing contacts) to `scale` of the final ones; bounds and drag follow."""
    utils.growParticles(scale / state["scale"], updateMass=False)
    state["scale"] = scale
    bounds.aabbEnlargeFactor = max(1.0, 1.0 / scale)
    for k, drag in enumerate(drags):
        drag.nu = DRAG_NU[k] / scale  # drag -6 pi nu r v stays -eta m_k v / tau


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
def step():
    n = O.iter + 1  # this runner is the last engine of step n
    if state["phase"] == "growth":
        set_scale(S0 + (1.0 - S0) * min(n, GROWTH_STEPS) / GROWTH_STEPS)
        if DUMP_EVERY and n % DUMP_EVERY == 0:
            write_dump("traj.dump", n)
        if n % THERMO_EVERY == 0:
            report("step %d scale %.6g phi %.10g ke %.6g" % (n, state["scale"], area_fraction(), utils.kineticEnergy()))
        exploded()  # every step: one C++ loop, and the next collider pass would hang on NaN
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
for body, k in zip(O.bodies, SPECIES):  # exact final radii: the product of growth factors is not
    body.shape.radius = RADII[k]
state["scale"] = 1.0
bounds.aabbEnlargeFactor = 1.0
for k, drag in enumerate(drags):
    drag.nu = DRAG_NU[k]
report("GRANOPACK growth steps=%d phi=%.17g max_overlap_rs=%.10g" % (O.iter, area_fraction(), max_overlap() / R_SMALL))

# --- relaxation at the final radii, until the largest overlap is below the tolerance ------
state["phase"] = "relax"
run(RELAX_STEPS)
final_overlap = max_overlap()
report("GRANOPACK relax steps=%d max_overlap_rs=%.10g converged=%d"
       % (O.iter - GROWN, final_overlap / R_SMALL, final_overlap < TOLERANCE))

# --- output: the final packing in LAMMPS dump format -------------------------------------
write_dump("final.dump", O.iter, state["scale"])
report("GRANOPACK done steps=%d n=%d phi=%.17g" % (O.iter, len(O.bodies), area_fraction()))
