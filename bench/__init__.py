"""The benchmarks: `python -m bench list` names them, `python -m bench run NAME` runs one."""
