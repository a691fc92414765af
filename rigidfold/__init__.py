"""rigidfold — freeform Resch-type origami tessellations (Tachi, ASME IDETC 2013).

The package re-exports the core type and one entry function per stage, nothing else.
"""

from .pattern import Pattern

__all__ = ["Pattern"]
__version__ = "0.1.0"
