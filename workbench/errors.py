"""Errors raised for bad user input, each naming the field, the value and the allowed range."""


class RailbenchInputError(ValueError):
    """Bad input: the message names the field (dotted path), the value given and what is allowed."""

    def __init__(self, field: str, value: object, allowed: str, detail: str = ""):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.detail = detail
        shown = repr(value)
        if len(shown) > 80:                 # a 400-digit integer or a whole table: say what it is
            shown = shown[:60] + f"... ({len(shown)} characters)"
        msg = f"{field} = {shown}: {allowed}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)

    def __reduce__(self):
        """Picklable with its own arguments, so that an error raised in a worker process reaches the
        parent intact (the default reduction passes only the message)."""
        return (type(self), (self.field, self.value, self.allowed, self.detail))


class DivergenceError(RuntimeError):
    """A variant's time integration produced non-finite or runaway values."""

    def __init__(self, variant_index: int, label: str, step: int, time_s: float):
        self.variant_index = variant_index
        self.label = label
        self.step = step
        self.time_s = time_s
        super().__init__(
            f"variant {variant_index} ({label!r}) diverged at step {step} (t = {time_s:.6g} s): "
            "non-finite or runaway state; reduce run.time_step_s or check the parameters"
        )

    def __reduce__(self):
        return (type(self), (self.variant_index, self.label, self.step, self.time_s))
