"""Several processes, one run: `jax.distributed` under brax's multi-process PPO.

brax's PPO already trains over every device of every process: it `pmap`s over the local
devices and its gradient all-reduce spans the processes (on a CPU through gloo). What a run
adds on top is here:
  * the topology, from train.py's flags or the standard environment variables
    (JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, JAX_PROCESS_ID), checked before anything
    starts, and `jax.distributed.initialize` called before JAX touches a device;
  * `is_primary()`: process 0 alone writes the run directory (config, checkpoints, progress,
    export, summary, figures); the others train and write nothing;
  * `agree(ok)`: a decision that process 0 took (say, that the run directory can be used) is
    shared by every process, so a refusal ends every process at once instead of leaving the
    others waiting at the first collective.

Seeds: brax draws the network initialisation from the run's seed alone (identical on every
process) and the environments' keys from `fold_in(seed key, process index)`, so the processes
roll out different episodes, and a fixed seed with a fixed process and device count gives the
same run again, bit for bit.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

ENV_COORDINATOR = "JAX_COORDINATOR_ADDRESS"
ENV_NUM_PROCESSES = "JAX_NUM_PROCESSES"
ENV_PROCESS_ID = "JAX_PROCESS_ID"


class DistributedError(RuntimeError):
    """Another process of the run refused to go on or was lost; this one stops too."""


@dataclasses.dataclass(frozen=True)
class Topology:
    """Where this process sits in a multi-process run.

    Attributes:
      coordinator: "HOST:PORT" of process 0's coordination service.
      num_processes: processes in the run (>= 1).
      process_id: this process's index, 0 <= process_id < num_processes.
    """

    coordinator: str
    num_processes: int
    process_id: int

    @classmethod
    def resolve(cls, coordinator: Optional[str], num_processes: Optional[int],
                process_id: Optional[int]) -> Optional["Topology"]:
        """The topology from the flags, each falling back on its environment variable; None
        for a single-process run (nothing given). Raises ValueError naming the flag."""
        coordinator = coordinator or os.environ.get(ENV_COORDINATOR) or None
        num_processes = num_processes if num_processes is not None else _env_int(
            ENV_NUM_PROCESSES, "--num-processes")
        process_id = process_id if process_id is not None else _env_int(
            ENV_PROCESS_ID, "--process-id")
        if coordinator is None and num_processes is None and process_id is None:
            return None
        if coordinator is None or num_processes is None or process_id is None:
            raise ValueError(
                "a multi-process run needs all three of --coordinator HOST:PORT, "
                "--num-processes N and --process-id I (or JAX_COORDINATOR_ADDRESS, "
                "JAX_NUM_PROCESSES, JAX_PROCESS_ID)")
        host, _, port = coordinator.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--coordinator must be HOST:PORT with a port in 1..65535, got "
                             f"{coordinator!r}")
        if num_processes < 1:
            raise ValueError(f"--num-processes must be >= 1, got {num_processes}")
        if not 0 <= process_id < num_processes:
            raise ValueError(f"--process-id must be in [0, {num_processes - 1}] for "
                             f"--num-processes {num_processes}, got {process_id}")
        return cls(coordinator, num_processes, process_id)

    def initialize(self, heartbeat_timeout_s: int = 30, connect_timeout_s: int = 120,
                   shutdown_timeout_s: int = 3600) -> None:
        """Joins the run (`jax.distributed.initialize`); must precede any use of a device.

        A process that is lost (killed, its host gone) stops sending heartbeats; after
        `heartbeat_timeout_s` the coordination service ends every other process with an
        error instead of leaving them waiting. `connect_timeout_s` bounds the wait for all
        processes to join.

        After training, process 0 alone finishes its validation, exports the policy and runs
        the summary episodes, while the others wait for it at JAX's shutdown barrier as they
        exit; `shutdown_timeout_s` bounds that wait. JAX's default, 300 s, can be shorter
        than that work on a loaded CPU, and a process that times out there ends process 0
        too, with an abort, before it has written summary.json.
        """
        import warnings

        import jax

        # jax 0.9 runs pmap as a shard_map over the global mesh, and brax 0.14.2's PPO then
        # fails across processes (`jnp.mean` of the pmapped metrics: "CopyArrays only supports
        # destination device list of the same size"). The classic pmap, with per-process
        # outputs, trains; the flag is deprecated (removed in jax 0.10, where brax does not
        # run anyway: it calls jax.device_put_replicated), hence the silenced warning.
        # Single-process runs keep jax's default.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            jax.config.update("jax_pmap_shmap_merge", False)
        jax.distributed.initialize(
            coordinator_address=self.coordinator, num_processes=self.num_processes,
            process_id=self.process_id, initialization_timeout=connect_timeout_s,
            heartbeat_timeout_seconds=heartbeat_timeout_s,
            shutdown_timeout_seconds=shutdown_timeout_s)


def _env_int(name: str, flag: str) -> Optional[int]:
    value = os.environ.get(name)
    if value in (None, ""):
        return None
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{name} (or {flag}) must be an integer, got {value!r}") from None


def is_primary() -> bool:
    """True in process 0 (and in a single-process run): the process that writes."""
    import jax

    return jax.process_index() == 0


def agree(ok: bool, what: str) -> None:
    """Every process learns whether all of them are `ok`; raises DistributedError in the
    ones that are, naming `what`, if any is not (the one that is not raises its own error).
    A no-op in a single-process run."""
    import jax

    if jax.process_count() == 1:
        return
    import numpy as np
    from jax.experimental import multihost_utils

    flags = np.asarray(multihost_utils.process_allgather(np.int32(ok)))
    if ok and not flags.all():
        raise DistributedError(f"process(es) {np.flatnonzero(flags == 0).tolist()} could not "
                               f"go on ({what}); see their output")
