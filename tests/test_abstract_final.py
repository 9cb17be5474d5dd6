"""Equinox's abstract/final rule across the package: every method of a
Module is abstract where it is declared or final where it is implemented
(no subclass overrides behaviour it inherits), and an abstract quantity a
subclass provides as a field or a property is an `eqx.AbstractVar`, not an
abstract property."""

import importlib
import inspect
import pkgutil

import equinox as eqx

import flexjax


def _classes():
    modules = [importlib.import_module(m.name) for m in pkgutil.walk_packages(flexjax.__path__, "flexjax.")
               if not m.name.endswith(("__main__", ".cli"))]
    found = {c for m in modules for _, c in inspect.getmembers(m, inspect.isclass)
             if issubclass(c, eqx.Module) and c.__module__.startswith("flexjax")}
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}")


def _abstract(member) -> bool:
    target = member.fget if isinstance(member, property) else member
    return bool(getattr(target, "__isabstractmethod__", False))


def test_no_module_overrides_a_concrete_method():
    overridden = []
    for cls in _classes():
        for name in vars(cls):
            if name.startswith("__"):
                continue
            base = next((b for b in cls.__mro__[1:] if name in vars(b)), None)
            inherited = None if base is None else vars(base)[name]
            behaviour = inspect.isfunction(inherited) or isinstance(inherited, property | classmethod | staticmethod)
            if behaviour and base.__module__.startswith("flexjax") and not _abstract(inherited):
                overridden.append(f"{cls.__qualname__}.{name} overrides {base.__qualname__}.{name}")
    assert not overridden, overridden


def test_abstract_quantities_are_abstract_vars():
    properties = [f"{cls.__qualname__}.{name}" for cls in _classes() for name, member in vars(cls).items()
                  if isinstance(member, property) and _abstract(member)]
    assert not properties, properties
