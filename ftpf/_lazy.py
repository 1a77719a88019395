"""A package's modules, loaded when first used as its attributes: after a bare ``import ftpf``,
``ftpf.plant.contact`` imports :mod:`ftpf.plant.contact` then (the layer packages import
nothing themselves, so ``import ftpf`` and the command line's ``--help`` stay fast)."""

from __future__ import annotations

import importlib
import importlib.util


def submodules(package: str):
    """A module ``__getattr__`` for ``package`` that imports its submodule of that name."""

    def __getattr__(name: str):
        if not name.startswith("_") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module '{package}' has no attribute '{name}'")

    return __getattr__
