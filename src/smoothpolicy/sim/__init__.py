"""sim layer (see DESIGN.md): MuJoCo model adapter, Gymnasium environments, batched rollouts, disturbances.

Importing this package registers the Gymnasium ids ``smoothpolicy/<Name>-v0`` of every task
(:func:`smoothpolicy.sim.env.register_envs`).
"""

from smoothpolicy.sim.env import register_envs as _register_envs

ENV_IDS = tuple(_register_envs())
