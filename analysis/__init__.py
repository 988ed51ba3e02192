"""Scripts that made the committed measurements beside them; run each from the repository root as
`python -m analysis.NAME` (README.md in this folder lists them and the data)."""
