"""vah: Verify-Adapt-Hold for manipulated claims in multi-robot fleets."""

__version__ = "0.1.0"
