"""The MuJoCo model of the vehicle (docs/architecture.md). Importing it routes MuJoCo's
warnings into our messages (:mod:`movingmass.mujoco.log`: no MUJOCO_LOG.TXT in the working folder)."""

from movingmass.mujoco import log as _log

_log.install()
