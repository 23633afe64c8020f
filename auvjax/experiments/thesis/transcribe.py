"""One-off: transcribe the shared reference's chapter 6 (../shared/reference/study-tables.md) into chapter6.json.

The reference is the thesis's chapter 6 (Y. Sola, ENSTA Bretagne) copied by script from its text
file; this reads its index, its 28 tables and its 16 training-curve lists and writes them, values
as printed (JSON number literals with the printed digits, "X" as null, Σ‖u‖ in units of 1e5), to
auvjax/experiments/thesis/chapter6.json, which the project reads at run time (never the shared folder).
`parse_reference` is also what tests/scripts/test_thesis_reference.py re-parses the reference with.
Run: .venv/bin/python -m auvjax.experiments.thesis.transcribe [--reference PATH] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

REFERENCE = Path("..") / "shared" / "reference" / "study-tables.md"  # beside the repository root (run from there)
OUT = Path(__file__).resolve().parent / "chapter6.json"
SOURCE = ("Y. Sola, PhD thesis (ENSTA Bretagne), chapter 6: Tables 6.1-6.28 and the training lists "
          "'number of success for each 100 episodes'; transcribed by auvjax/experiments/thesis/transcribe.py from the "
          "shared reference study-tables.md (itself copied by script from the thesis's text file), values as printed")
NOTES = {"(Success)": "a row computed over the successful test episodes only; the others over all test episodes",
         "Mean of Σ‖u‖ (·10^5)": "printed x 10^-5: the value in units of 1e5 (as the thesis prints it)",
         "null": "X in the thesis: no value (the SAC had no successful episode)",
         "test_episodes": "per controller; PID and SAC share their waypoints and currents"}
DEFAULT_TEST_EPISODES = 500  # per controller, the reference's header; Tables 6.27-6.28 say otherwise in a note

_INDEX_ROW = re.compile(r"^\| (6\.\d+) \| ([\d.]+)(\*?) \| (\w+)[^|]* \| ([^|]+) \| ([^|]+) \| (\d+) \|$")
_HEADING = re.compile(r"^### Table (6\.\d+) — (.+)$")
_METRIC_ROW = re.compile(r"^\| ([^|]+?) \| ([^|]+?) \| ([^|]+?) \|$")
_TEST_EPISODES = re.compile(r"computed on (\d+) episodes per controller")
_CURVE = re.compile(r"^- §([\d.]+) — (.+?)\. Successes produced by: (.+?)\. Stated run length: (.+?)\. "
                    r"Entries: (\d+)\. Used for: (.+?)\.$")
_TABLE_RANGE = re.compile(r"Tables? (6\.\d+)(?:–(6\.\d+))?")


def _number(text: str) -> str | None:
    """A printed value kept as its text ("1.50", "6"); "X" is None."""
    if text == "X":
        return None
    float(text)  # every printed value is a plain number: anything else is a parse error
    return text


def _used_for(text: str) -> list[str]:
    match = _TABLE_RANGE.search(text)
    if match is None:
        return []
    first, last = (int(part.split(".")[1]) for part in (match.group(1), match.group(2) or match.group(1)))
    return [f"6.{n}" for n in range(first, last + 1)]


def parse_reference(text: str) -> dict[str, Any]:
    """{"tables": [...], "curves": [...]} of the reference text; metric values as their printed strings (None: X)."""
    lines = text.splitlines()
    index = {m.group(1): m for m in map(_INDEX_ROW.match, lines) if m}
    tables: list[dict[str, Any]] = []
    curves: list[dict[str, Any]] = []
    current: dict[str, Any] | None = None
    for i, line in enumerate(lines):
        if line.startswith("## ") and current is not None:
            current = None
        heading = _HEADING.match(line)
        if heading:
            row = index[heading.group(1)]
            current = {"table": heading.group(1), "section": row.group(2), "section_inferred": row.group(3) == "*",
                       "task": row.group(4), "state_vector": row.group(5).strip(),
                       "learning_variant": row.group(6).strip(), "model_episodes": int(row.group(7)),
                       "test_episodes": DEFAULT_TEST_EPISODES, "caption": heading.group(2), "rows": []}
            tables.append(current)
            continue
        if current is not None:
            episodes = _TEST_EPISODES.search(line)
            if episodes:
                current["test_episodes"] = int(episodes.group(1))
            metric = _METRIC_ROW.match(line)
            if metric and metric.group(1) != "Metric" and not metric.group(1).startswith("---"):
                current["rows"].append({"metric": metric.group(1), "pid": _number(metric.group(2)),
                                        "sac": _number(metric.group(3))})
        curve = _CURVE.match(line)
        if curve:
            produced_by, run_length = curve.group(3), curve.group(4)
            after = re.search(r"after (?:the first )?(\d+) (?:softer-|default-)?PID episodes", produced_by + run_length)
            curves.append({"section": curve.group(1), "description": curve.group(2),
                           "produced_by": "PID teacher" if produced_by.startswith("PID teacher") else "SAC",
                           "produced_by_note": produced_by, "stated_run_length": int(run_length.split()[0]),
                           "stated_run_length_note": run_length, "after_pid_episodes": int(after.group(1)) if after
                           else 0, "stated_entries": int(curve.group(5)), "used_for": _used_for(curve.group(6)),
                           "successes": json.loads(lines[i + 1].strip().strip("`"))})
    return {"tables": tables, "curves": curves}


def to_json_text(data: dict[str, Any]) -> str:
    """The document as JSON whose metric values are number literals with the printed digits ("1.50" stays 1.50)."""
    marked = {**data, "tables": [{**t, "rows": [{k: f"@num:{v}@" if k != "metric" and v is not None else v
                                                  for k, v in row.items()} for row in t["rows"]]}
                                 for t in data["tables"]]}
    return re.sub(r'"@num:([^"@]+)@"', r"\1", json.dumps(marked, ensure_ascii=False, indent=2)) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m auvjax.experiments.thesis.transcribe",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--reference", type=Path, default=REFERENCE, help="the shared reference (default %(default)s)")
    parser.add_argument("--out", type=Path, default=OUT, help="the JSON written (default %(default)s)")
    args = parser.parse_args()
    from auvjax.files.results import write_text_atomic

    parsed = parse_reference(args.reference.read_text(encoding="utf-8"))
    write_text_atomic(args.out, to_json_text({"source": SOURCE, "notes": NOTES, **parsed}))
    print(f"{len(parsed['tables'])} tables, {len(parsed['curves'])} curves -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
