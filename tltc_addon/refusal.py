"""The one exception type of a set-up the user can fix, with a stable code: plain Python, so the
pure modules (photo) raise it as the Blender-side checks (refusals) do."""


class Refusal(Exception):
    """A set-up the user can fix: `code` is stable (tests and callers read it), the message says how."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code

    @property
    def message(self) -> str:
        return str(self)
