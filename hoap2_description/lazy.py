"""Package attributes imported on first use.

A package's ``__init__`` that imports its submodules eagerly makes every command load NumPy,
SciPy and the model libraries before it can even print its ``--help``. With ``lazy_attributes``
the package names its exports and their modules, and each is imported when first read.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(package: str, exports: Mapping[str, str], namespace: dict[str, Any]
                    ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose module namespace is ``namespace``.

    exports: attribute name -> the module that defines it. Any other submodule of the package is
    reachable as an attribute too, as it was when the package imported it eagerly; other names
    raise ``AttributeError``.
    """

    def __getattr__(name: str) -> Any:
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        if importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module '{package}' has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*namespace, *exports})

    return __getattr__, __dir__
