"""Rollouts in MJX: a given dz sequence for one episode, and a controller's closed loop over a
batch of episodes spread over this process's devices."""

from __future__ import annotations

import weakref
from typing import Dict

import jax
import jax.numpy as jnp
from brax.envs.base import State

from grind_mjx.control import (applied_action, classical, compensate_gravity, removal,
                               tool_estimate, tool_normal_angle_deg)
from grind_mjx.control.state import EpisodeParams
from grind_mjx.mjx.batching import as_device_values, over_local_devices_batched
from grind_mjx.mjx.env import REMOVAL_METRIC_KEYS, GrindEnv


def _trace_row(env: GrindEnv, state: State, nxt: State, tool_pose: bool = True
               ) -> Dict[str, jax.Array]:
    """What a rollout records of one control step (`state` before it, `nxt` after); with
    `tool_pose`, also "wrench_raw" and "tool_normal_angle_deg"."""
    removal_keys = REMOVAL_METRIC_KEYS if env.cfg.removal.enabled else ()
    row = {k: nxt.metrics[k] for k in ("normal_force_n", "force_error_n", "in_contact")
           + removal_keys}
    row.update(reward=nxt.reward, done=nxt.done, wrench=nxt.info["wrench"], obs=state.obs,
               tcp_pos_m=nxt.pipeline_state.site_xpos[env.cell.ids.tcp_site])
    if tool_pose:
        site_rot = nxt.pipeline_state.site_xmat[env.cell.ids.ft_site]
        cstate = nxt.info["control"]
        row.update(wrench_raw=uncompensated(env, nxt.info["wrench"], site_rot, cstate.params),
                   tool_normal_angle_deg=tool_normal_angle_deg(site_rot, cstate.plate_normal,
                                                               jnp))
    return row


def _tool_follows(cfg) -> bool:
    """Whether a cell's closed-loop rollouts record the tool's pose rows: where the tool turns
    or its estimate or fixture is off. Elsewhere the evaluation's program stays as it was."""
    return cfg.tool_axis != "vertical" or cfg.tool_estimate_randomised or cfg.fixture_randomised


def uncompensated(env: GrindEnv, wrench, site_rot, params: EpisodeParams):
    """The sensor's reading before compensation (6,) (N, N m) from the compensated `wrench`
    (6,): the tool's estimated weight put back (`control.compensate_gravity` undone, to float32
    rounding). Only the rollouts record it, so the training program is left as it was."""
    zero = jnp.zeros(3)
    weight_f, weight_t = compensate_gravity(zero, zero, site_rot,
                                            *tool_estimate(env.cell.consts, params), jnp)
    return wrench - jnp.concatenate([weight_f, weight_t])


def _removal_row(env: GrindEnv, final: State) -> Dict[str, jax.Array]:
    """The removal at an episode's end (`control.removal.end_fields`; {} with removal off).
    Leading batch axes of `final` carry over."""
    cstate = final.info["control"]
    if cstate.removal is None:
        return {}
    origin = jnp.asarray(env.cell.consts.removal_origin_xy_m, jnp.float32)[cstate.params.part]
    return removal.end_fields(cstate.removal, origin, env.cfg, jnp)


def _removal_stops_at_the_end(ended, state: State, nxt: State):
    """(`nxt` with `state`'s removal where the episode had `ended` (terminated) before this
    step, the new `ended`). The rollouts step a terminated episode on; its grid must stay
    where the episode ended, as the twin's does. Batched states take an (E,) `ended`. With
    removal off `ended` is None and `nxt` is returned as it is (the program is unchanged)."""
    if ended is None:
        return nxt, None

    def keep(old, new):
        return jnp.where(ended.reshape(ended.shape + (1,) * (new.ndim - ended.ndim)), old, new)

    before, after = state.info["control"].removal, nxt.info["control"].removal
    control = nxt.info["control"]._replace(removal=jax.tree_util.tree_map(keep, before, after))
    return nxt.replace(info={**nxt.info, "control": control}), ended | (nxt.done > 0)


def _not_ended(env: GrindEnv, shape=()):
    """The rollouts' `ended` flags at the start: False per episode with removal on, else None."""
    return jnp.zeros(shape, bool) if env.cfg.removal.enabled else None


def make_rollout(env: GrindEnv):
    """A jitted `rollout(params, actions, key) -> trace` for one episode, vmappable.

    Args (of the returned function):
      params: `EpisodeParams` of scalars; actions: (T,) actions in [-1, 1]; key: PRNG key.
    Returns:
      dict of (T,) arrays "normal_force_n", "force_error_n", "in_contact", "reward", "done",
      "action" (the action applied: `grind_mjx.control.applied_action`),
      "tool_normal_angle_deg" (`control.tool_normal_angle_deg`), and "wrench" (T, 6),
      "wrench_raw" (T, 6) (`uncompensated`), "tcp_pos_m" (T, 3) and "obs" (T, obs) (the
      observation each action was chosen on); with
      removal on, also "cutting_speed_m_per_s" (T,) and the end state of removal
      (`_removal_row`). The episode is not reset after a termination: read "done";
      its removal stops there.
    """

    def rollout(params: EpisodeParams, actions: jax.Array, key: jax.Array) -> Dict[str, jax.Array]:
        state = env.reset_with_params(params, key)

        def one(carry, action):
            state, ended = carry
            nxt, ended = _removal_stops_at_the_end(ended, state, env.step(state, action[None]))
            applied = applied_action(state.info["control"], action, env.cfg, jnp)
            return (nxt, ended), {**_trace_row(env, state, nxt), "action": applied}

        (final, _), trace = jax.lax.scan(one, (state, _not_ended(env)), actions)
        return {**trace, **_removal_row(env, final)}

    return jax.jit(rollout)


_DZ_ROLLOUTS: "weakref.WeakKeyDictionary[GrindEnv, object]" = weakref.WeakKeyDictionary()


def dz_rollout(env: GrindEnv):
    """`make_rollout(env)`, made once per environment and kept while the environment lives
    (each new jit wrapper would trace MJX again)."""
    if env not in _DZ_ROLLOUTS:
        _DZ_ROLLOUTS[env] = make_rollout(env)
    return _DZ_ROLLOUTS[env]


def make_closed_loop_rollout(env: GrindEnv, act, steps: int | None = None):
    """A jitted batch rollout of a controller: `run(params, keys, choice, shared) -> trace`.

    Args:
      act: `act(obs (obs,), memory (MEMORY_SIZE,), choice, shared) -> (action (1,), memory)`,
        pure; `choice` is per episode (e.g. which controller), `shared` is common to all
        episodes (e.g. policy parameters).
      steps: control steps per episode (default: the config's episode length).
    Each episode's memory starts as `classical.initial_memory` with the tuned schedule.
    The returned function takes `EpisodeParams` of (E,) arrays, (E, 2) keys, (E,) choices and
    the shared pytree, and returns (E, T) traces as `make_rollout` (its tool pose rows only
    where `_tool_follows`), plus "action". The batch is spread over this process's devices
    (`grind_mjx.mjx.batching`), so a CPU split into devices evaluates on all its cores.
    """
    steps = steps or env.cfg.episode_steps
    act_batch = jax.vmap(act, in_axes=(0, 0, 0, None))
    row_batch = jax.vmap(lambda state, nxt: _trace_row(env, state, nxt,
                                                       _tool_follows(env.cfg)))

    def episodes(params, keys, choice, shared):
        # vmap inside the scan, as brax's training unroll has it: the environment's jitted
        # period is then called with the same kind of values as in training and reuses its
        # trace (`GrindEnv.__init__`).
        state = as_device_values(jax.vmap(env.reset_with_params)(params, keys))

        def one(carry, _):
            state, memory, ended = carry
            action, memory = act_batch(state.obs, memory, choice, shared)
            nxt, ended = _removal_stops_at_the_end(ended, state,
                                                   jax.vmap(env.step)(state, action))
            applied = applied_action(state.info["control"], action[:, 0], env.cfg, jnp)
            return (nxt, memory, ended), {**row_batch(state, nxt), "action": applied}

        memory = jax.vmap(lambda k: classical.initial_memory(
            k, classical.TUNED_SCHEDULE, jnp))(params.stiffness_n_per_m)
        ended = _not_ended(env, params.stiffness_n_per_m.shape)
        (final, _, _), trace = jax.lax.scan(one, (state, memory, ended), None, length=steps)
        trace = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), trace)  # (T, E) -> (E, T)
        return {**trace, **_removal_row(env, final)}

    return over_local_devices_batched(episodes, in_axes=(0, 0, 0, None))
