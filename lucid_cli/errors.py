"""Errors a user can cause. The CLI prints each as one line and exits non-zero."""


class LucidError(Exception):
    """A problem with the user's input or store, with a message that names the fix."""


class ConfigError(LucidError):
    pass


class StageError(LucidError):
    pass


class NotBuiltError(StageError):
    pass


class ArtifactError(LucidError):
    pass


class Interrupted(LucidError):
    """Ctrl-C or SIGTERM during a build: finished stages and the build's checkpoints are kept."""

    exit_code = 130
