"""rigidfold — freeform Resch-type origami tessellations (Tachi, ASME IDETC 2013).

The package re-exports the core type and one entry function per stage, nothing else.
Importing it does no work and needs none of the optional extras (``sim``, ``rig``).
"""

from .develop import develop
from .foldfile import read_fold, read_pattern, write_fold
from .motion import fold_path
from .mesh import load_surface
from .pattern import Pattern
from .solve import solve
from .tessellate import tessellate

__all__ = ["Pattern", "load_surface", "tessellate", "solve", "develop", "fold_path",
           "read_fold", "read_pattern", "write_fold"]
__version__ = "0.1.0"
