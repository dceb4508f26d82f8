"""The former home of the glide regulators, kept so that ``movingmass.glide_control`` still works.

They live in :mod:`movingmass.control.glide` (every control law is in ``movingmass.control``);
this module re-exports its public names.
"""

from movingmass.control.glide import *  # noqa: F401,F403
from movingmass.control.glide import __all__  # noqa: F401
