"""`python -m auvjax.vehicles check FILE.json [...]`: check vehicle files (or shipped names) before a run.

Each file is read as every command reads it (`auvjax.vehicles.load`: the schema and the physical
checks, docs/vehicle-file.md); prints `FILE: ok` for each, or one line `error: ...` and exits 2.
`python -m auvjax.vehicles schema` prints the JSON Schema.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from auvjax import vehicles
from auvjax.vehicles.schema import schema


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auvjax.vehicles", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    check = commands.add_parser("check", help="check vehicle files (paths ending in .json) or shipped names")
    check.add_argument("files", nargs="+", metavar="FILE")
    commands.add_parser("schema", help="print the vehicle file's JSON Schema")
    args = parser.parse_args(argv)
    if args.command == "schema":
        print(json.dumps(schema(), indent=1))
        return 0
    for name in args.files:
        try:
            data = vehicles.load(name)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"{name}: ok ({len(data['thrusters']['value'])} thrusters)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
