"""The README's "How to add ..." examples run as printed: each registers its entry from user
code and runs a search with it (figures off, to keep the suite fast)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def sections() -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    architecture = text[text.index("## Architecture"):]
    parts = re.split(r"^### (How to add [^\n]*)$", architecture, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def blocks(section: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```$", section, flags=re.M | re.S)


def test_the_readme_shows_how_to_add_each_kind_of_entry():
    assert {"How to add an algorithm", "How to add a family and an objective",
            "How to add a figure"} <= set(sections())


@pytest.mark.parametrize("title", ["How to add an algorithm",
                                   "How to add a family and an objective",
                                   "How to add a figure"])
def test_an_example_registers_its_entry_and_runs(tmp_path, title):
    section = sections()[title]
    figures = title == "How to add a figure"   # the others run without figures: faster
    for config in blocks(section, "yaml"):
        name = re.match(r"# (\S+\.yaml)\n", config).group(1)
        (tmp_path / name).write_text(config + ("" if figures else "plots: false\n"))
    code = "\n".join(blocks(section, "python"))
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    folders = [path for path in (tmp_path / "results").iterdir()]
    assert len(folders) == 1 and (folders[0] / "pareto.csv").exists()
    assert (folders[0] / "best.json").exists() and result.stdout.strip()
    if figures:
        assert "front_bars.png" in result.stdout
        assert "The first objective of every point of the front" in (
            folders[0] / "report.md").read_text()


def test_the_architecture_table_names_every_module():
    architecture = (ROOT / "README.md").read_text().split("## Architecture", 1)[1]
    missing = [str(path.relative_to(ROOT)) for path in sorted((ROOT / "search").rglob("*.py"))
               if path.name not in ("__init__.py", "__main__.py")
               and f"`{path.name}`" not in architecture
               and f"/{path.name}`" not in architecture]
    assert missing == []
