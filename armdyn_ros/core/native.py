"""The compiled C kernels: which exist, which are built, and loading them.

A kernel is a file ``armdyn_ros/**/_native_<name>.c``; setup.py compiles each
into the extension module of the same dotted path (``scripts/setup.sh`` does
it in place).  Each has a pure-Python/numpy fallback in the module that uses
it, so the package works without a compiler, only slower.  ``ARMDYN_NATIVE=0``
in the environment forces the fallbacks (to compare the two paths).
"""

from __future__ import annotations

import glob
import importlib
import os
from types import ModuleType

_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # armdyn_ros/
_PARENT = os.path.dirname(_PACKAGE_DIR)


def kernel_modules() -> list[str]:
    """Dotted module names of the kernels whose C sources ship with this package."""
    sources = glob.glob(os.path.join(_PACKAGE_DIR, "**", "_native_*.c"), recursive=True)
    return sorted(os.path.splitext(os.path.relpath(src, _PARENT))[0].replace(os.sep, ".")
                  for src in sources)


def enabled() -> bool:
    """False when ``ARMDYN_NATIVE=0`` asks for the numpy fallbacks."""
    return os.environ.get("ARMDYN_NATIVE", "1") != "0"


def load(dotted: str) -> ModuleType | None:
    """The built kernel module, or None (not built, or disabled by ``ARMDYN_NATIVE=0``)."""
    if not enabled():
        return None
    try:
        return importlib.import_module(dotted)
    except ImportError:
        return None


def missing() -> list[str]:
    """Kernels with a C source but no importable build (ignores ``ARMDYN_NATIVE``)."""
    absent = []
    for name in kernel_modules():
        try:
            importlib.import_module(name)
        except ImportError:
            absent.append(name)
    return absent


def all_built() -> bool:
    """True when every kernel source has an importable build."""
    return not missing()
