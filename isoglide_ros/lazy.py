"""Re-exports that import their module on first use, for the packages whose modules are
heavy (scipy's optimizers, Ruckig, matplotlib): ``import isoglide_ros.planning`` stays cheap,
``isoglide_ros.planning.plan_ruckig`` still works."""

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]],
                 all_names: list[str]) -> tuple[Callable[[str], Any], Callable[[], list]]:
    """A package's module-level ``__getattr__`` and ``__dir__`` for `exports` ({module: its
    exported names}, modules relative to `package`), checked against its ``__all__``."""
    module_of = {name: module for module, names in exports.items() for name in names}
    if sorted(module_of) != sorted(all_names):
        raise ImportError(f'{package}: __all__ and its exports differ: '
                          f'{sorted(set(module_of) ^ set(all_names))}')
    namespace = importlib.import_module(package).__dict__

    def getattr_(name: str) -> Any:
        """A re-exported name: imports its module on first use."""
        if name not in module_of:
            raise AttributeError(f'module {package!r} has no attribute {name!r}')
        value = getattr(importlib.import_module(f'{package}.{module_of[name]}'), name)
        namespace[name] = value     # found directly from now on
        return value

    def dir_() -> list:
        return sorted(set(namespace) | set(all_names))

    return getattr_, dir_


__all__ = ['lazy_exports']
