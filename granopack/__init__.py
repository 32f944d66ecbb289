"""granopack: where do local volume-fraction fluctuations in dense granular packings come from?

Pipeline stages, one module each, data flowing one way:
engines -> io (Packing) -> tessellation -> stats -> granocentric / compare -> store -> campaign -> cli.
"""
from importlib.metadata import PackageNotFoundError, version

from .box import Box
from .errors import InputError
from .tessellation import Tessellation, laguerre

try:
    __version__ = version("granopack")
except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
    __version__ = "0+unknown"

__all__ = ["Box", "InputError", "Tessellation", "laguerre", "__version__"]
