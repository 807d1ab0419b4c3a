"""The MJX side: the environment, its training wrappers, rollouts and device batching (JAX).
Imports task/, control/ and twin.cell; importing it sets XLA's CPU flags (`grind_mjx.runtime`)."""

from grind_mjx import runtime as _runtime

# XLA's CPU flags before JAX starts its backend (the arm steps up to 1000x faster), and MJX
# imported quietly, before brax (which imports MJX) is
_runtime.import_mjx()
