"""auvjax/experiments/thesis/chapter6.json, the thesis's chapter-6 numbers the package ships, against the shared
reference.

The first test is explicitly about the shared data: it re-parses ../shared/reference/study-tables.md
(beside the repository root) with auvjax/experiments/thesis/transcribe.py and asserts the shipped file equals
it table by table and curve by curve. The others need the shipped file alone.
"""

import decimal
import json
from pathlib import Path

import pytest

from auvjax.experiments.thesis import transcribe

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "auvjax" / "experiments" / "thesis" / "chapter6.json"
REFERENCE = REPO.parent / "shared" / "reference" / "study-tables.md"
RATES = ("Success rate (%)", "Collision rate (%)", "Timeout failure rate (%)")
# Rates no count out of the table's test episodes gives (rounded to 0.1 %): Table 6.23's four odd tenths (the
# reference's note), 6.27's SAC collision printed "7" (419 episodes: 29 give 6.9 %) and 6.28's PID success
# 96.0 (406 episodes: 390 give 96.1 %).
NOT_COUNTS = {("6.23", "pid", "Success rate (%)"), ("6.23", "pid", "Collision rate (%)"),
              ("6.23", "sac", "Success rate (%)"), ("6.23", "sac", "Collision rate (%)"),
              ("6.27", "sac", "Collision rate (%)"), ("6.28", "pid", "Success rate (%)")}


def printed(data):
    """The document with every metric value as its printed text (None for X)."""
    return {**data, "tables": [{**t, "rows": [{k: v if k == "metric" or v is None else str(v) for k, v in r.items()}
                                              for r in t["rows"]]} for t in data["tables"]]}


@pytest.fixture(scope="module")
def shipped():
    """The shipped file, its numbers read as Decimal so the printed digits stay ("1.50", "6")."""
    return printed(json.loads(SHIPPED.read_text(encoding="utf-8"), parse_float=decimal.Decimal))


def rows(table):
    return {r["metric"]: r for r in table["rows"]}


def test_thesis_reference__shipped_json_equals_the_shared_reference_table_by_table(shipped):
    if not REFERENCE.is_file():
        pytest.skip(f"the shared reference {REFERENCE} is absent (this test compares the shipped file with it)")
    parsed = transcribe.parse_reference(REFERENCE.read_text(encoding="utf-8"))
    assert [t["table"] for t in shipped["tables"]] == [t["table"] for t in parsed["tables"]]
    for ours, theirs in zip(shipped["tables"], parsed["tables"], strict=True):
        assert ours == theirs, f"Table {theirs['table']} differs from the reference"
    assert [c["section"] for c in shipped["curves"]] == [c["section"] for c in parsed["curves"]]
    for ours, theirs in zip(shipped["curves"], parsed["curves"], strict=True):
        assert ours == theirs, f"the curve of §{theirs['section']} differs from the reference"


def test_thesis_reference__28_tables_of_12_rows_for_6_1_and_13_for_the_others(shipped):
    assert [t["table"] for t in shipped["tables"]] == [f"6.{n}" for n in range(1, 29)]
    assert [len(t["rows"]) for t in shipped["tables"]] == [12] + [13] * 27
    assert "(Success) Mean number of steps" not in rows(shipped["tables"][0])
    assert [t["test_episodes"] for t in shipped["tables"]] == [500] * 26 + [419, 406]
    # X only in the SAC's five (Success) rows of 6.26 and 6.28 (0 successes)
    missing = {(t["table"], r["metric"], side) for t in shipped["tables"] for r in t["rows"]
               for side in ("pid", "sac") if r[side] is None}
    assert missing == {(t, r["metric"], "sac") for t in ("6.26", "6.28") for r in shipped["tables"][0]["rows"][8:]
                       } | {(t, "(Success) Mean number of steps", "sac") for t in ("6.26", "6.28")}
    source = shipped["source"]
    assert "chapter 6" in source and "Sola" in source and "transcribed" in source and "reference" in source


def test_thesis_reference__values_as_printed(shipped):
    tables = {t["table"]: rows(t) for t in shipped["tables"]}
    assert (tables["6.1"]["Success rate (%)"]["pid"], tables["6.1"]["Success rate (%)"]["sac"]) == ("96.0", "86.4")
    assert tables["6.3"]["Mean of dδ (m)"]["pid"] == "1.50"  # trailing zero kept
    assert tables["6.20"]["Timeout failure rate (%)"]["sac"] == "6"
    assert tables["6.21"]["Collision rate (%)"]["pid"] == tables["6.22"]["Collision rate (%)"]["pid"] == "8"
    assert tables["6.24"]["Timeout failure rate (%)"]["sac"] == "11"
    assert tables["6.27"]["Collision rate (%)"]["sac"] == "7"
    # Σ‖u‖ stays in units of 1e5, as printed: every value between 0.5 and 5
    energy = [float(r[side]) for t in tables.values() for name, r in t.items() if "Σ‖u‖" in name
              for side in ("pid", "sac") if r[side] is not None]
    assert len(energy) == 28 * 4 - 2 and all(0.5 < value < 5 for value in energy)


def test_thesis_reference__every_curve_has_its_stated_entries_and_its_run_length(shipped):
    curves = {c["section"]: c for c in shipped["curves"]}
    assert len(curves) == 16
    for section, curve in curves.items():
        assert len(curve["successes"]) == curve["stated_entries"], section
        assert all(0 <= count <= 100 for count in curve["successes"]), section
    # The one mismatch the reference names: §6.3.2.3 is stated as 3400 episodes, its list has 33 blocks.
    off = {s for s, c in curves.items() if len(c["successes"]) * 100 != c["stated_run_length"]}
    assert off == {"6.3.2.3"} and len(curves["6.3.2.3"]["successes"]) == 33
    assert {s for s, c in curves.items() if c["produced_by"] == "PID teacher"} == {"6.4.2.1", "6.4.2.3", "6.4.4.1",
                                                                                  "6.4.4.2"}
    assert {s: c["after_pid_episodes"] for s, c in curves.items() if c["after_pid_episodes"]} == {"6.4.2.2": 600,
                                                                                                 "6.4.2.4": 400}


def test_thesis_reference__rates_sum_to_100_and_are_counts_but_for_the_known_exceptions(shipped):
    not_counts = set()
    for table in shipped["tables"]:
        r, n = rows(table), table["test_episodes"]
        for side in ("pid", "sac"):
            # Every table's three rates sum to 100 (6.23's too, though they are no counts out of 500).
            assert sum(float(r[rate][side]) for rate in RATES) == pytest.approx(100.0, abs=0.05), table["table"]
            for rate in RATES:
                value = float(r[rate][side])
                if not any(round(100 * k / n, 1) == value for k in range(n + 1)):
                    not_counts.add((table["table"], side, rate))
    assert not_counts == NOT_COUNTS
