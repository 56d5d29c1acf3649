"""Lazy re-exports for the curated namespaces (PEP 562): a name is imported from its
module when it is first used, so importing a namespace stays cheap."""

from __future__ import annotations

from importlib import import_module


def lazy_namespace(package: str, names: dict[str, str]):
    """``__getattr__`` and ``__dir__`` for ``package`` re-exporting ``names`` (name ->
    module relative to ``package``)."""
    mod_globals = import_module(package).__dict__

    def __getattr__(name: str):
        if name in names:
            value = getattr(import_module(f".{names[name]}", package), name)
            mod_globals[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(mod_globals) | set(names))

    return __getattr__, __dir__
