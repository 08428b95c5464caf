"""``formation export``: the scenario of one run of a campaign as a TOML file (campaigns.export)."""

from __future__ import annotations

import argparse


__all__ = ["NAME", "register", "run"]

NAME = "export"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation export``."""
    p = subparsers.add_parser(NAME, help="write the scenario of run K of a campaign as a TOML file",
                              description="Write the scenario of run K of the campaign in DIR as FILE.toml; "
                                          "'formation simulate FILE.toml' reproduces the run bit for bit on "
                                          "the same machine.")
    p.add_argument("dir", metavar="DIR", help="folder of 'formation ensemble' or 'formation sweep'")
    p.add_argument("--run", dest="run_index", type=int, required=True, metavar="K",
                   help="run index (column 'run' of runs.csv)")
    p.add_argument("--out", required=True, metavar="FILE.toml",
                   help="scenario file to write; never a file of the campaign; inside the campaign folder or "
                        "over a file that is not an exported scenario only with --force")
    p.add_argument("--force", action="store_true",
                   help="write inside the campaign folder (not over its files), or replace a file that is not "
                        "an exported scenario")
    return p


def run(args: argparse.Namespace) -> int:
    """Export the run; 0 when written."""
    from campaigns.export import export_run

    path = export_run(args.dir, args.run_index, args.out, force=args.force)
    print(f"wrote {path}")
    return 0
