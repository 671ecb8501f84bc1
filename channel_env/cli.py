"""Command-line helpers shared by ``channel-bench``, ``channel-train`` and ``channel-bridge``.

:class:`ArgumentParser` is :class:`argparse.ArgumentParser` whose errors for a mistyped flag or an
invalid choice end with the closest valid ones (``did you mean --workers?``), as every other error of
these tools names its fix. (Python 3.14's ``suggest_on_error`` does this for choices only, and only
there.) Standard library only: the bridge imports it on a vehicle.

Arguments: those of :class:`argparse.ArgumentParser`.
"""

from __future__ import annotations

import argparse
import difflib
import re


def suggest(word: str, options, n: int = 1) -> list[str]:
    """The ``n`` entries of ``options`` closest to ``word`` (difflib ratio >= 0.6; fewer when none is), best first."""
    return difflib.get_close_matches(word, list(options), n=n, cutoff=0.6)


class ArgumentParser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` with "did you mean" hints; see the module docstring. Flags are
    never abbreviated (``allow_abbrev=False`` unless given): a prefix that happens to match one flag today
    would silently mean another when a flag is added."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message):
        super().error(message + self._hint(message))

    def parse_known_args(self, args=None, namespace=None):
        # A mistyped flag is named first, with its hint, before argparse reports what it then misses
        # (``--mision m.toml`` would otherwise say only "one of the arguments ... is required").
        import sys

        tokens = list(sys.argv[1:] if args is None else args)
        known = set(self._flags()) | {"--help"}
        unknown = []
        for token in tokens:
            if token == "--":
                break
            flag = token.split("=", 1)[0]
            if flag.startswith("--") and flag not in known:
                unknown.append(token)
        if unknown:
            self.error(f"unrecognized arguments: {' '.join(unknown)}")
        return super().parse_known_args(args, namespace)

    def _flags(self) -> list[str]:
        return [s for a in self._actions for s in a.option_strings if s.startswith("--")]

    def _hint(self, message: str) -> str:
        m = re.match(r"unrecognized arguments: (.*)", message)
        if m:
            hints = []
            for token in m.group(1).split():
                flag = token.split("=", 1)[0]
                if flag.startswith("-"):
                    close = suggest(flag, self._flags())
                    hints.append(f"{flag}: did you mean {' or '.join(close)}?" if close else
                                 f"{flag} is not an option of {self.prog} (see {self.prog} --help)")
            return ("; " + "; ".join(hints)) if hints else ""
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2)) or [c.strip() for c in m.group(2).split(",")]
            close = suggest(m.group(1), choices)
            return f"; did you mean {' or '.join(close)}?" if close else ""
        return ""
