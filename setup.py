"""Build the compiled pieces, when they can be built: the CGAL regular triangulations behind
`granopack.laguerre` (2D, and 3D).

Everything else is declared in pyproject.toml. CGAL (header-only; Debian's libcgal-dev, or
``module load cgal`` / conda's ``cgal-cpp`` on a cluster) and GMP/MPFR are installed by
./bootstrap on Debian. Without CGAL's headers, or with ``GRANOPACK_NO_EXTENSION=1`` in the
environment of ``pip install``, the package installs without the extension and the
tessellation runs on its qhull fallback (granopack/_triangulation_qhull.py; `granopack doctor`
says which backend is in use). A compiler error in the extension skips it the same way
(``optional=True``), so an install never fails for want of the fast path.
"""
import os
import sys
from pathlib import Path

from setuptools import setup

#: The header that tells whether CGAL is there.
CGAL_HEADER = Path("CGAL") / "Regular_triangulation_2.h"
#: The compiled modules built on CGAL (module -> sources); the 2D one has a pure-Python fallback.
CGAL_MODULES = {"granopack._regular": ["granopack/_regular.cpp"], "granopack._regular3": ["granopack/_regular3.cpp"]}
#: The compiled modules that need the C++ standard library only (each has a NumPy fallback):
#: the one-pass number parser of the LAMMPS dump reader.
PLAIN_MODULES = {"granopack._textscan": ["granopack/_textscan.cpp"], "granopack._granocentric": ["granopack/_granocentric.cpp"]}
#: Flags of a plain module beyond -O2 (the model's loops vectorise; none changes a result, see the file).
PLAIN_FLAGS = {"granopack._granocentric": ["-O3", "-fno-trapping-math", "-fno-math-errno", "-ffp-contract=off"]}


def include_dirs() -> list[Path]:
    """Where a C++ compiler looks for headers: the compiler's defaults and the usual variables
    (CPATH, CPLUS_INCLUDE_PATH, C_INCLUDE_PATH, CGAL_DIR, CONDA_PREFIX, the environment
    modules' *_ROOT/*_HOME/*_DIR of CGAL)."""
    dirs = [Path("/usr/include"), Path("/usr/local/include"), Path(sys.prefix) / "include"]
    for var in ("CPATH", "CPLUS_INCLUDE_PATH", "C_INCLUDE_PATH"):
        dirs += [Path(d) for d in os.environ.get(var, "").split(os.pathsep) if d]
    for var in ("CGAL_DIR", "CGAL_ROOT", "CGAL_HOME", "EBROOTCGAL", "CONDA_PREFIX"):
        if os.environ.get(var):
            dirs += [Path(os.environ[var]), Path(os.environ[var]) / "include"]
    return dirs


def cgal_include() -> Path | None:
    """The include folder holding CGAL's headers, or None."""
    return next((d for d in include_dirs() if (d / CGAL_HEADER).is_file()), None)


def extensions() -> list:
    if os.environ.get("GRANOPACK_NO_EXTENSION", "") not in ("", "0"):
        print("granopack: GRANOPACK_NO_EXTENSION is set: installing without the compiled extensions "
              "(the tessellation uses its qhull fallback, the dump reader NumPy)", file=sys.stderr)
        return []
    try:
        from pybind11.setup_helpers import Pybind11Extension
    except ImportError:
        print("granopack: pybind11 is not importable: installing without the compiled extension", file=sys.stderr)
        return []
    plain = [Pybind11Extension(module, sources, cxx_std=17, extra_compile_args=["-O2", "-DNDEBUG", *PLAIN_FLAGS.get(module, ())], optional=True)
             for module, sources in PLAIN_MODULES.items()]
    where = cgal_include()
    if where is None:
        print(f"granopack: CGAL's headers ({CGAL_HEADER}) not found: installing without the compiled extension "
              "(the tessellation uses its qhull fallback; for the fast one install CGAL, GMP and MPFR, or set "
              "CPATH to CGAL's include folder, and reinstall)", file=sys.stderr)
        return plain
    return plain + [
        Pybind11Extension(
            module,
            sources,
            cxx_std=17,
            include_dirs=[str(where)],
            # -ffp-contract=off: no fused multiply-adds where the target has them (aarch64), so the
            # compiled strip stays bitwise equal to its NumPy oracle (tests/test_tessellation_compiled.py)
            extra_compile_args=["-O2", "-ffp-contract=off", "-DNDEBUG", "-DCGAL_NDEBUG"],
            libraries=["gmp", "mpfr"],
            optional=True,  # a failed compile leaves the fallback, not a failed install
        )
        for module, sources in CGAL_MODULES.items()
    ]


setup(ext_modules=extensions())
