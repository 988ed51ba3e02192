"""What to run: the paper's presets and the one resolver that turns a preset, a spec file, flags, a
claim or a search candidate into a sweep and its instances (spec.py)."""
