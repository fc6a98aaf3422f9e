"""Benchmark sections of docs/benchmarks.md: each writer replaces its own marked section and
keeps the rest of the file, even where the marker text is quoted in prose."""

from __future__ import annotations

from hierplan.bench.report import kept_sections, replace_section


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
