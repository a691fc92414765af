"""rigidfold — freeform Resch-type origami tessellations (Tachi, ASME IDETC 2013).

The package re-exports the core type and one entry function per stage, nothing else.
Importing it does no work and needs none of the optional extras (``sim``, ``rig``).
"""

from .fold import read_fold, read_pattern, write_fold
from .mesh import load_surface
from .pattern import Pattern
from .tessellate import tessellate

__all__ = ["Pattern", "load_surface", "tessellate", "read_fold", "read_pattern", "write_fold"]
__version__ = "0.1.0"
