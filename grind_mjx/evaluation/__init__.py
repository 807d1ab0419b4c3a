"""Judging a policy: the twin evaluation and its sweeps, the MJX child process, the report,
plots, the PI baselines and pictures. No JAX in this process: MJX runs in `mjx_child`."""
