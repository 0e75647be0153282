"""``make demo``: the paper's Fig. 4 scenario, end to end, with a report of what happened."""

from __future__ import annotations

import sys

from .cli import main as cli_main


def main() -> int:
    return cli_main(["simulate", "--scenario", "paper_fig4"])


if __name__ == "__main__":
    sys.exit(main())
