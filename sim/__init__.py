"""MuJoCo model of a sheet as hinged thick panels (issue 7; needs the ``sim`` extra).

``build_model`` builds the MuJoCo model of a crease pattern cut from a ``Sheet``;
``simulate`` answers "can this sheet fold along this path" with a ``SimResult``. Importing
the package imports no mujoco: the functions that need it import it and, when it is
missing, raise an ``InputError`` naming the extra (``pip install 'rigidfold[sim]'``).
"""

from .materials import Material, Sheet, material
from .model import build_model
from .result import SimResult, Verdict
from .simulate import simulate

__all__ = ["build_model", "simulate", "Sheet", "Material", "material", "SimResult",
           "Verdict"]
