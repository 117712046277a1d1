"""The paper's tables (Markdown + LaTeX) and figures (PNG), from artifacts only."""

from lucid_cli.report.build import ROLES, build_report

__all__ = ["ROLES", "build_report", "report_command"]


def report_command(*args, **kwargs):
    """`lucid report` (see collect.report_command); imported lazily, it needs the stage registry."""
    from lucid_cli.report.collect import report_command as run

    return run(*args, **kwargs)
