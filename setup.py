"""Build the one compiled piece: the CGAL regular triangulation behind `granopack.laguerre`.

Everything else is declared in pyproject.toml. CGAL (header-only, Debian's libcgal-dev) and
GMP/MPFR are installed by ./bootstrap.
"""
from pybind11.setup_helpers import Pybind11Extension
from setuptools import setup

setup(
    ext_modules=[
        Pybind11Extension(
            "granopack._regular",
            ["granopack/_regular.cpp"],
            cxx_std=17,
            extra_compile_args=["-O2", "-DNDEBUG", "-DCGAL_NDEBUG"],
            libraries=["gmp", "mpfr"],
        )
    ]
)
