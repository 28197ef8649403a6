"""The method registry: ``METHODS.make(name, ...)``."""

from vah.registry import Registry

METHODS = Registry("method")
