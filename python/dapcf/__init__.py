"""DAPCF: disturbance-aware planning and control for quadrotor flight in narrow space.

The real-time core is C++ (``dapcf._core``); this package configures it, runs missions and
experiments, records logs and draws plots.
"""
from __future__ import annotations

import os as _os

# Developer builds: a _core built by plain CMake lives outside the package (see CMakeLists).
_dev_core = _os.environ.get("DAPCF_CORE_DIR")
if _dev_core:
    __path__.append(_os.path.abspath(_dev_core))  # type: ignore[name-defined]

from ._core import ConfigError  # noqa: E402  (C++ ConfigError, a ValueError)

__all__ = ["ConfigError", "__version__"]
__version__ = "0.1.0"
