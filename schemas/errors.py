"""The one error type a decoder raises, so callers can reject input with a reason."""


class SchemaError(ValueError):
    """A payload that is not a valid message of the expected stream.

    ``field`` names where the problem is (dotted path, ``"<envelope>"`` or
    ``"<bytes>"``) and ``problem`` says what is wrong with it.
    """

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")
