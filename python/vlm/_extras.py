"""The optional dependencies: the one home of the distribution's name and of the message that
says which extra to install when one is missing."""

from __future__ import annotations

import importlib
from typing import Any

#: The distribution's name in the Python package registry (the import name is ``vlm``).
DISTRIBUTION = "vlm-propulsion"


def install_hint(extra: str) -> str:
    """The command that installs `extra`: ``pip install 'vlm-propulsion[dask]'``."""
    return f"pip install '{DISTRIBUTION}[{extra}]'"


def require(module: str, extra: str, what: str) -> Any:
    """Imports an optional dependency, or raises ImportError naming `what` needs it and the
    extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"{what} needs {module.split('.')[0]}: {install_hint(extra)}") from e
