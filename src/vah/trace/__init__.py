"""Traces: the JSON record of one run (docs/trace-format.md), its I/O and its validator."""

from vah.trace.io import load_trace, write_trace
from vah.trace.validate import Violation, check_trace, validate_trace

__all__ = ["Violation", "check_trace", "load_trace", "validate_trace", "write_trace"]
