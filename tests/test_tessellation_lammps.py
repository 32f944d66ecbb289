"""Laguerre cells against LAMMPS' own `compute voronoi/atom radius` (voro++ inside the real `lmp`)."""
import shutil
import subprocess

import numpy as np
import pytest

from granopack import Box, laguerre
from granopack.synthetic import bidisperse_disks

from factories import write_lammps_data

LAMMPS_INPUT = """\
units lj
dimension 2
atom_style sphere
boundary p p p
read_data data.in
comm_modify cutoff 10
compute rad all property/atom radius
variable r atom c_rad
compute vor all voronoi/atom radius v_r
dump d all custom 1 vor.dump id c_vor[1] c_vor[2]
dump_modify d format float %.17g sort id
run 0
"""


@pytest.mark.skipif(shutil.which("lmp") is None, reason="needs Debian's lammps (./bootstrap installs it)")
@pytest.mark.parametrize("seed, workers", [(1, 1), (2, 2)])
def test_areas_and_neighbour_counts_match_lammps_voronoi(tmp_path, seed, workers):
    pos, rad, box = bidisperse_disks(600, 0.74, seed=seed, radii=(0.43, 0.29))
    length = write_lammps_data(tmp_path / "data.in", pos, rad, box, title="granopack oracle")
    (tmp_path / "in.vor").write_text(LAMMPS_INPUT)
    subprocess.run(["lmp", "-in", "in.vor", "-log", "none", "-screen", "none"], cwd=tmp_path, check=True, timeout=120)
    ref = np.loadtxt(tmp_path / "vor.dump", skiprows=9)
    t = laguerre(pos, rad, Box.square(length), workers=workers)
    # column 1 is area × lz (lz = 1 here); column 2 counts the edges plus the two z faces
    np.testing.assert_allclose(t.areas, ref[:, 1], rtol=0, atol=1e-10 * length**2 / len(rad))
    np.testing.assert_array_equal(t.neighbour_counts, ref[:, 2].astype(int) - 2)
