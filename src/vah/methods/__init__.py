"""Methods: the baselines and VAH, each one registered implementation of `Controller`."""

from vah.methods import naive, nominal, oracle, vah, vah_plus, verify_first  # noqa: F401  (registration)
from vah.methods.base import Controller, Fleet
from vah.methods.registry import METHODS

__all__ = ["METHODS", "Controller", "Fleet"]
