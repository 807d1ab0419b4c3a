"""brax's training wrapping of the grinding environment: a reset that draws a new episode, and
the privileged critic's observation."""

from __future__ import annotations

from typing import Dict

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper
from brax.envs.wrappers import training as brax_training

from grind_mjx import control


class FreshResetWrapper(Wrapper):
    """Auto-reset that draws a new episode on every reset.

    brax's `AutoResetWrapper` restores a cached first state, so every episode of an environment
    would replay one randomised sample. This wrapper calls the environment's `reset` with a new
    key whenever an episode ends, and keeps the episode bookkeeping of `EpisodeWrapper`.
    """

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["reset_rng"] = rng
        return state

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:
            state.info["steps"] = jnp.where(state.done, 0, state.info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        keys = jax.vmap(jax.random.split)(state.info["reset_rng"])
        kept = ("control", "rng", "wrench")

        def pick(new, old):
            done = jnp.reshape(state.done, state.done.shape + (1,) * (old.ndim - state.done.ndim))
            return jnp.where(done > 0, new, old)

        current = (state.pipeline_state, {k: state.info[k] for k in kept}, state.obs)

        def with_fresh_episodes(_):
            fresh = self.env.reset(keys[:, 1])
            return jax.tree_util.tree_map(
                pick, (fresh.pipeline_state, {k: fresh.info[k] for k in kept}, fresh.obs), current)

        # The reset (a new part's path, posture and relief for every environment) is computed
        # only in the steps where some episode of the batch ended: most steps none does.
        pipeline_state, fresh_info, obs = jax.lax.cond(
            jnp.any(state.done > 0), with_fresh_episodes, lambda _: current, None)
        info = {**state.info, **fresh_info}
        info["reset_rng"] = keys[:, 0]
        return state.replace(pipeline_state=pipeline_state, obs=obs,
                             info=info)


class PrivilegedCriticWrapper(Wrapper):
    """The observation as brax's asymmetric actor-critic reads it: a dict of "state" (the
    policy's observation, unchanged) and "privileged_state" (it, then
    `control.privileged_state`: stiffness, delay and the true force, for the critic alone).

    Wraps one `GrindEnv` (inside the batching). brax's PPO networks pick "state" for the
    policy and "privileged_state" for the value (`grind_mjx.training.policy.network_factory`).
    """

    @property
    def observation_size(self) -> Dict[str, int]:
        size = self.env.observation_size
        return {"state": size, "privileged_state": size + len(control.PRIVILEGED_LAYOUT)}

    def reset(self, rng: jax.Array) -> State:
        return self._with_privileged(self.env.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        return self._with_privileged(self.env.step(state.replace(obs=state.obs["state"]), action))

    def _with_privileged(self, state: State) -> State:
        extra = control.privileged_state(state.info["control"], state.info["wrench"],
                                         state.metrics["force_error_n"], self.env.cfg, jnp)
        return state.replace(obs={"state": state.obs,
                                  "privileged_state": jnp.concatenate([state.obs, extra])})


def wrap_for_training(env: Env, episode_length: int, action_repeat: int = 1,
                      randomization_fn=None, privileged_critic: bool = False) -> Wrapper:
    """brax's training wrapping (batching, episode length) with `FreshResetWrapper` as the reset.

    `env` is a `GrindEnv` (vmapped here); the signature is brax's `wrap_env_fn`, plus
    `privileged_critic` (`PrivilegedCriticWrapper`, `ppo.privileged_critic`).
    """
    if randomization_fn is not None:
        raise ValueError("randomization_fn is not used: GrindEnv randomises in its own reset")
    if privileged_critic:
        env = PrivilegedCriticWrapper(env)
    env = brax_training.VmapWrapper(env)
    env = brax_training.EpisodeWrapper(env, episode_length, action_repeat)
    return FreshResetWrapper(env)
