"""The one place that imports mujoco, lazily, with the error that names the extra."""

from __future__ import annotations

from types import ModuleType

from rigidfold.errors import InputError

EXTRA_MESSAGE = "the `sim` extra is not installed: pip install 'rigidfold[sim]'"


def require_mujoco() -> ModuleType:
    """Import and return ``mujoco``, or raise :class:`InputError` naming the extra."""
    try:
        import mujoco
    except ImportError as err:
        raise InputError(f"{EXTRA_MESSAGE} ({err})") from None
    version = tuple(int(x) for x in mujoco.__version__.split(".")[:3] if x.isdigit())
    if version < (4, 0, 1):
        # 4.0.0's sparse Cholesky gives Newton a wrong Hessian on sparse constraint
        # Jacobians (MUJOCO.md): exactly these models
        raise InputError(f"mujoco {mujoco.__version__} is too old: the `sim` extra needs "
                         "mujoco >= 4.0.1 (pip install -U 'rigidfold[sim]')")
    return mujoco
