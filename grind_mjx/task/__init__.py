"""The task as data: configs and their validation, MJCF names, surfaces, workpieces, scoring.
numpy only: imports nothing of grind_mjx outside task/, and never JAX or MuJoCo."""
