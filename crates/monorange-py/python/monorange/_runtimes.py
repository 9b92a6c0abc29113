"""The inference runtimes that pip installed beside this package.

The native module loads ONNX Runtime and OpenVINO as shared libraries at run time.
Installed with pip, the package depends on the ``onnxruntime`` and ``openvino``
wheels, whose libraries sit inside those packages; this points the native module at
them. A choice already made wins: ``MONORANGE_ORT_LIB`` / ``ORT_DYLIB_PATH`` /
``MONORANGE_OPENVINO_LIB`` or ``MONORANGE_HOME`` (a checkout's ``.monorange``).
Nothing is imported: the packages are only looked up, so no second copy of a
runtime is loaded into the process.
"""

from __future__ import annotations

import glob
import importlib.util
import os
from typing import Dict, Optional

# (environment variable the native module reads, the choices that come before it,
#  the package, the library's pattern inside it)
_LIBRARIES = (
    ("MONORANGE_ORT_LIB", ("ORT_DYLIB_PATH",), "onnxruntime", os.path.join("capi", "libonnxruntime.so*")),
    ("MONORANGE_OPENVINO_LIB", (), "openvino", os.path.join("libs", "libopenvino_c.so*")),
)


def _package_library(package: str, pattern: str) -> Optional[str]:
    """The library inside an installed package, without importing it."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    for root in (spec.submodule_search_locations or []) if spec else []:
        # The shortest name is the library itself (libx.so.1.2 before libx.so.1.2.dbg, say).
        hits = sorted(glob.glob(os.path.join(root, pattern)), key=len)
        if hits:
            return hits[0]
    return None


def point_at_installed() -> Dict[str, str]:
    """Sets the variables of the libraries found in installed packages, where no
    choice was made; what it set, variable to path."""
    chosen = {}
    if os.environ.get("MONORANGE_HOME"):
        return chosen
    for var, before, package, pattern in _LIBRARIES:
        if any(os.environ.get(v) for v in (var, *before)):
            continue
        path = _package_library(package, pattern)
        if path is not None:
            os.environ[var] = path
            chosen[var] = path
    return chosen


def libraries() -> Dict[str, Optional[str]]:
    """The runtime libraries the native module will load, as far as the
    environment says (``None``: its own search, in ``MONORANGE_HOME`` or ``.monorange``)."""
    return {
        "onnxruntime": os.environ.get("MONORANGE_ORT_LIB") or os.environ.get("ORT_DYLIB_PATH"),
        "openvino": os.environ.get("MONORANGE_OPENVINO_LIB"),
    }
