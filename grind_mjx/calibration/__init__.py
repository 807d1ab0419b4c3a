"""A cell's parameters from a recorded pass: the recording routine and the fit
(docs/real-cell.md)."""
