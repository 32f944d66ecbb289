"""Every small data file the io / stats / analyze tests read, named once (MDAnalysis style).

square4*: four unit disks on a square lattice of spacing 2 in a 4 × 4 box, so every Laguerre
cell is a 2 × 2 square: φ_i = π/4, 4 neighbours, gaps 0 (radius 1) or 1 (radius 0.5).
"""
from pathlib import Path

DATA = Path(__file__).parent / "data"

#: Three frames: (t=100) id type x y z radius, ids shuffled; (t=200) columns shuffled, radius
#: 0.5; (t=300) scaled xs ys zs with diameter 2 and the box at [-2, 2) × [10, 14).
SQUARE4 = DATA / "square4.dump"
SQUARE4_GZ = DATA / "square4.dump.gz"
#: The first frame of SQUARE4 with walls on x and y (boundary 'ff ff pp').
SQUARE4_WALLS = DATA / "square4_walls.dump"
#: The first frame of SQUARE4, then a second one cut after two of its four atom lines.
TRUNCATED = DATA / "truncated.dump"
#: The first frame with 'abc' for y on line 12.
BAD_FIELD = DATA / "bad_field.dump"
#: The first frame with nan for x on line 11.
NAN = DATA / "nan.dump"
#: The first frame without a radius column.
NO_RADIUS = DATA / "no_radius.dump"
#: A frame declaring 0 atoms.
ZERO_ATOMS = DATA / "zero_atoms.dump"
#: Bytes that are not text.
BINARY = DATA / "binary.dump"
#: YADE textExt export (id_x_y_z_r_matId) with '# cell 4 4 1': the square4 disks, two of them
#: outside the cell (x = 5, y = -1) to be folded back in.
YADE_CELL = DATA / "yade_cell.txt"
#: Plain CSV, header 'frame,x,y,radius', frames 7 and 8 of three disks each.
EXPERIMENT_CSV = DATA / "experiment.csv"
#: An analysis file of schema version 1, written by granopack 0.1.0 (main at a734ef1) from
#: SQUARE4's frames 0 and 2 (length unit mm): no positions, cell areas or phi_global; frame
#: groups 000000, 000001 in analysis order.
ANALYSIS_V1 = DATA / "square4_v1.h5"
