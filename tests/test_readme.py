"""The README stays true: its Python example runs, its parameter table is the one the Specs
make, its figures are the ones make bench stored, and its layout table names every folder."""

import json
import pathlib
import re
import sys

from its_sim_node.validation import figures

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_readme_python_examples_run(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # as a reader runs them: from the checkout
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has no Python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    assert "StepReport" in capsys.readouterr().out


def _between(text: str, start: str, end: str) -> str:
    assert start in text and end in text, f"README.md lacks {start} ... {end}"
    return text.split(start, 1)[1].split(end, 1)[0].strip("\n")


def test_the_parameter_table_is_what_its_parameters_prints():
    from its_analysis_node.app.reference import parameter_table

    table = _between(
        README.read_text(),
        "<!-- its parameters --markdown -->",
        "<!-- end of its parameters --markdown -->",
    )
    assert table == parameter_table(markdown=True), "regenerate with: its parameters --markdown"


def test_the_figures_are_those_make_bench_stored():
    store = figures.STORE
    stored = json.loads(store.read_text()) if store.exists() else {}
    text = README.read_text()
    for page in ("performance", "accuracy"):
        assert figures.block(text, page) == figures.render(stored, page), (
            f"the README's {page} figures differ from {store.name}; make bench writes both"
        )


def test_the_layout_table_names_every_folder():
    text = README.read_text()
    layout = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    for package in ("its_sim_node", "its_analysis_node"):
        for folder in (ROOT / package).iterdir():
            if folder.is_dir() and (folder / "__init__.py").exists():
                assert f"`{package}/{folder.name}/`" in layout, folder


def test_the_reliability_sections_case_count_is_the_suites():
    import subprocess

    said = re.search(r"against one launched system[^.]*?: (\d+) cases", README.read_text())
    assert said, "README.md's reliability section gives no case count"
    collected = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"]
        + [str(ROOT / "tests" / "launch" / "test_bad_input.py")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    count = re.search(r"(\d+) tests? collected", collected.stdout)
    assert count, collected.stdout + collected.stderr
    assert int(said.group(1)) == int(count.group(1)), "update the README's case count"
