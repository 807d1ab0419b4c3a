"""The C-MuJoCo side: the compiled cell (model, ids, start postures), the twin and the batched
twin. Imports task/ and control/ only; never JAX."""
