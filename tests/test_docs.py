"""The user-facing text names only files the repository has: every path of the README, docs/,
policies/README.md, eval/SWEEPS.md and surrogate_fit/REPORT.md exists (BENCHMARKS.md, the measured
history, may name files since removed: git has them)."""
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAGES = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")),
         "policies/README.md", "eval/SWEEPS.md", "surrogate_fit/REPORT.md"]
# a repository path with a file extension, not part of a longer path or word
PATH = re.compile(r"(?<![\w/.-])((?:sim|rl|eval|bench|tests|docs|models|policies|scripts|surrogate_fit)/"
                  r"[\w./-]*\w\.(?:py|md|json|xml|sh|msgpack|png|stl|gif))")


@pytest.mark.parametrize("page", PAGES)
def test_the_page_names_only_files_that_exist(page):
    text = (ROOT / page).read_text()
    named = {p for p in PATH.findall(text) if "NAME" not in p}  # NAME: a placeholder (policies/NAME.msgpack)
    assert named or page != "README.md", "the README names no file: the pattern is broken"
    missing = sorted(p for p in named if not (ROOT / p).exists())
    assert not missing, f"{page} names missing files: {missing}"
