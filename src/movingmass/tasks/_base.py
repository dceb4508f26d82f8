"""The base of the tasks: dm_control's control.Task with the Control Suite's conventions.

The same contract as ``dm_control.suite.base.Task`` (a ``random`` RandomState built from a seed,
actions written to the actuators' ctrl in model order, the action spec from the actuators'
ranges, ``initialize_episode`` ending in ``after_step``), on ``dm_control.rl.control`` alone:
importing ``dm_control.suite`` loads every suite domain (~0.8 s), which ``import
movingmass.envs`` should not pay for (docs/benchmarks.md, imports). The suite's reward colouring
(``visualize_reward``) is left out: it recolours materials our models do not have.
"""

from __future__ import annotations

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control

__all__ = ["Task"]


class Task(control.Task):
    """A continuous-control task: each action element is one actuator's ctrl (MJCF order).

    random: a ``numpy.random.RandomState``, an integer seed, or None (seeded by the OS); the
    task draws all its randomness (initial states, noise) from :attr:`random`.
    """

    def __init__(self, random=None):
        if not isinstance(random, np.random.RandomState):
            random = np.random.RandomState(random)
        self._random = random

    @property
    def random(self) -> np.random.RandomState:
        """The task's RandomState."""
        return self._random

    def action_spec(self, physics):
        """A BoundedArraySpec (nu,) of the actuators' ctrl ranges (unbounded where unlimited)."""
        return dm_mujoco.action_spec(physics)

    def initialize_episode(self, physics):
        """Subclasses set the initial state, then delegate here."""
        self.after_step(physics)

    def before_step(self, action, physics):
        """ctrl = action."""
        physics.set_control(action)

    def after_step(self, physics):
        """Nothing by default."""
