"""The command-line tools' help: every option with its default, where it has one. No ROS here."""
import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults formatter, quiet about the defaults that say nothing (None, an
    off flag, an empty list): the help text says what happens without the option."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, [], argparse.SUPPRESS):
            return action.help
        return super()._get_help_string(action)
