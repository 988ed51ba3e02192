"""The errors a user can cause: the CLI prints them as one line and exits 2."""


class InputError(ValueError):
    """Invalid user input (a flag, a spec file, a value out of range)."""


class BodyError(InputError):
    """A body description that cannot be used (unknown model, bad field)."""
