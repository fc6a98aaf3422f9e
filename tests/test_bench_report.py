"""Benchmark sections of docs/benchmarks.md: each writer replaces its own marked section and
keeps the rest of the file, even where the marker text is quoted in prose; ``hierplan bench
--tables`` makes only the tables named (a malformed list exits 2) and writes them in place of
the same tables, keeping the rest; the speed targets of more fingers and of the whole command
have their rows (tiny settings; no timing is asserted)."""

from __future__ import annotations

import argparse

import pytest
from sweep_helpers import PUSH
from test_bench_calibration import FAKE

import hierplan
from hierplan import cli
from hierplan.bench.calibration import target_rows
from hierplan.bench.cli import table_names
from hierplan.bench.config import BenchConfig
from hierplan.bench.paper_tables import run, speed_target_table
from hierplan.bench.report import Report, kept_sections, replace_section, replace_tables
from hierplan.bench.tables import fingers_rows, process_row


def test_a_section_is_replaced_appended_and_kept(tmp_path):
    path = tmp_path / "b.md"
    path.write_text("intro <!-- family:begin --> in prose\n\n## X\n")
    replace_section(path, "family", "first")
    assert path.read_text().startswith("intro <!-- family:begin --> in prose\n\n## X\n")
    assert path.read_text().endswith("<!-- family:begin -->\nfirst\n<!-- family:end -->\n")
    replace_section(path, "family", "second")
    text = path.read_text()
    assert "first" not in text and "second" in text and "## X" in text
    replace_section(path, "clutter", "table")
    kept = kept_sections(path, ["family", "clutter", "none"])
    assert kept == (
        "<!-- family:begin -->\nsecond\n<!-- family:end -->\n\n"
        "<!-- clutter:begin -->\ntable\n<!-- clutter:end -->\n"
    )
    assert kept_sections(tmp_path / "missing.md", ["family"]) == ""


# ------------------------------------------------------------------ one table alone


def test_table_names_are_parsed_in_the_documents_order_and_bad_ones_refused():
    assert table_names("ii, Ib,targets") == ("Ib", "II", "targets")
    assert table_names("IIIA,iiia") == ("IIIa",)
    for bad, says in (
        ("IV", "unknown table 'IV'"),
        ("Ia,,II", "an empty table name"),
        ("", "an empty table name"),
    ):
        with pytest.raises(argparse.ArgumentTypeError, match=says):
            table_names(bad)


def test_a_malformed_tables_option_exits_2_with_the_choices(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", "--tables", "Ia,IV", "--no-write"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--tables: unknown table 'IV'; choose from e2e, Ia, Ib, II, IIIa, IIIb, targets" in err
    assert cli.main(["bench", "--family", "--tables", "II", "--no-write"]) == 2
    assert "not with --family" in capsys.readouterr().err


OLD = """# Benchmarks: the paper's Tables I-III

- Date: before

### End to end (object contacts to robot contacts, with backtracking)

old end-to-end table

old contact paths

### Table Ia: tumble, object-pose graph

old Ia

### Speed targets

old targets

Whole benchmark: 330 s.

<!-- family:begin -->
## The family of everyday tasks

### Per kind

family table
<!-- family:end -->
"""


def test_tables_made_alone_replace_their_own_sections_and_keep_the_rest(tmp_path):
    path = tmp_path / "benchmarks.md"
    path.write_text(OLD)
    replace_tables(path, ["### Table Ia: tumble, object-pose graph\n\nnew Ia\n"], "header")
    replace_tables(path, ["### Table II: tumble, combined vs hierarchical\n\nnew II"], "header")
    text = path.read_text()
    assert "old Ia" not in text and "new Ia\n\n### Speed targets\n\nold targets" in text
    assert (
        "old targets\n\n### Table II: tumble, combined vs hierarchical\n\nnew II\n\nWhole" in text
    )
    assert text.startswith(OLD.split("### Table Ia")[0])
    assert text.endswith(OLD.split("Whole benchmark: 330 s.\n")[1])
    missing = tmp_path / "new.md"
    replace_tables(missing, ["### A\n\na"], "# Head")
    assert missing.read_text() == "# Head\n\n### A\n\na\n"


def test_a_run_of_one_table_writes_only_that_table(tmp_path):
    models = tmp_path / "models"
    models.mkdir()
    for name in ("tumble", "shelf"):
        (models / f"{name}.yaml").write_text(
            PUSH.read_text().replace("name: push", f"name: {name}")
        )
    out = tmp_path / "benchmarks.md"
    out.write_text(OLD)
    cfg = BenchConfig(
        models=models, out=out, command="hierplan bench --tables e2e", tables=("e2e",)
    )
    doc = run(cfg, log=lambda _: None, calibration=FAKE)
    text = out.read_text()
    assert "old end-to-end table" not in text and "old contact paths" not in text
    for kept in (
        "- Date: before",
        "old Ia",
        "old targets",
        "Whole benchmark: 330 s.",
        "family table",
    ):
        assert kept in text
    section = text.split("### End to end")[1].split("### Table Ia")[0]
    assert "*Made alone: `hierplan bench --tables e2e`" in section
    assert "| tumble | success |" in section and "Contact-state paths held fixed" in section
    assert doc.startswith("# Benchmarks: the paper's Tables I-III") and "### Table Ia" not in doc
    # a table the file lacks goes before its closing line; the end-to-end plans, run, not shown
    command = "hierplan bench --tables IIIb --quick"
    cfg = BenchConfig(models=models, out=out, command=command, tables=("IIIb",), quick=True)
    doc = run(cfg, log=lambda _: None, calibration=FAKE)
    assert "### End to end" not in doc and "### Table IIIb: shelf, robot-contact graph" in doc
    again = out.read_text()
    assert again.split("### Table Ia")[0] == text.split("### Table Ia")[0]
    assert "old targets\n\n### Table IIIb: shelf, robot-contact graph\n\n*Made alone: " in again
    assert "| 12 |" in again.split("### Table IIIb")[1].split("Whole benchmark: 330 s.")[0]


def test_the_speed_targets_of_more_fingers_and_of_the_process_have_their_rows():
    push = hierplan.load_scenario(PUSH)
    three, four = fingers_rows(push, 6, 6, (30.0, 1e-4), lambda _: None)
    assert three[0].startswith("push robot-contact stage, 3 fingers, discretization 6 (target: ")
    assert "3x the 2-finger stage in the same run" in three[0]
    assert three[1] > 0.0 and three[2] is not None and three[3] == "-"
    assert (
        four[0]
        == "push whole plan, 4 fingers, discretization 6; no plan within the cap of 0.0001 s"
    )
    assert four[1:] == [5.0, None, "-"]
    raw = process_row(PUSH, 1, lambda _: None)
    (row,) = target_rows([raw], FAKE)
    assert row[0].startswith(
        "`hierplan plan push.yaml --quiet` as a process, median of 1 (target: "
    )
    assert "1.25x its stages' total" in row[0] and row[2].endswith("s") and row[3] > 0
    floor = float(raw[0].split("importing its libraries alone takes ")[1].split(" s)")[0])
    assert 0.0 < floor < raw[2]  # the libraries' imports are part of the whole process


def test_the_speed_targets_say_which_tables_were_not_run():
    rep = Report(log=lambda _: None)
    speed_target_table(rep, [["a", 1.0, 0.5, "-"]], FAKE, ["Ib", "II"])
    assert "Rows from Tables Ib, II are left out: not run by this command." in rep.sections[0]
