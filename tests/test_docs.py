"""The docs that are generated from code must match it."""

from pathlib import Path

from papac_net.docs import parameters_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_parameters_md_is_generated_from_the_code():
    assert (DOCS / "parameters.md").read_text() == parameters_markdown() + "\n", (
        "docs/parameters.md is stale: run `papac params > docs/parameters.md`"
    )
