"""Errors that reach the user as one line and an exit code, never as a traceback."""


class SceneError(Exception):
    """An invalid scene: names the file, the key path, what is wrong and what was expected.

    Rendered as ``error: FILE: KEY: reason (expected ...)``; the command line maps it to exit code 2.
    """

    def __init__(self, file, key, reason, expected=None):
        self.file = str(file)
        self.key = key
        self.reason = reason
        self.expected = expected
        super().__init__(self.line())

    def line(self):
        text = f"error: {self.file}: {self.key}: {self.reason}"
        if self.expected:
            text += f" (expected {self.expected})"
        return text


class UsageError(Exception):
    """A bad command line or output folder; exit code 2."""


class Diverged(Exception):
    """The simulation blew up; carries the diagnosis printed with exit code 3."""

    def __init__(self, diagnosis):
        self.diagnosis = diagnosis
        super().__init__(diagnosis)
