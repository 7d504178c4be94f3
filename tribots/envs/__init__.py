"""The intercept task as Gymnasium environments: ``tribots/Intercept-v0``.

Importing this package registers the id (it loads Gymnasium's registry only, not the
simulator); Gymnasium 1.x has no plug-in entry points, so without importing it name the
package in the id: ``gymnasium.make("tribots.envs:tribots/Intercept-v0", preset="lattice")``.
``gymnasium.make_vec(..., num_envs=N)`` gives the vector environment on the numba batch
simulator (:class:`tribots.envs.vector.InterceptVectorEnv`).
"""

ENV_ID = "tribots/Intercept-v0"


def register_envs() -> None:
    """Register ``tribots/Intercept-v0`` with Gymnasium (once)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(
        id=ENV_ID,
        entry_point="tribots.envs.intercept:InterceptEnv",
        vector_entry_point="tribots.envs.vector:InterceptVectorEnv",
    )


register_envs()

__all__ = ["ENV_ID", "register_envs"]
