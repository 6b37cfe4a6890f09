"""The front page and the docs: every relative link points at a file, and at a heading there."""

from __future__ import annotations

from pathlib import Path
import re

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / 'README.md', REPO / 'CHANGELOG.md', *sorted((REPO / 'docs').rglob('*.md'))]
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
README_LIMIT = 15 * 1024  # bytes: a front page read in five minutes


def slug(heading: str) -> str:
    """A heading's anchor as GitHub makes it."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def anchors(page: Path) -> set[str]:
    text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)  # no headings inside code blocks
    return {slug(m.group(1)) for m in re.finditer(r'(?m)^#+ (.*)$', text)}


def relative_links(page: Path) -> list[str]:
    text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)
    return [t for t in LINK.findall(text) if not re.match(r'[a-z]+:', t)]


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_relative_links_point_at_what_exists(page):
    broken = []
    for target in relative_links(page):
        path, _, anchor = target.partition('#')
        destination = (page.parent / path).resolve() if path else page
        if not destination.exists():
            broken.append(f'{target}: no file {destination}')
        elif anchor and destination.suffix == '.md' and anchor not in anchors(destination):
            broken.append(f'{target}: no heading #{anchor} in {destination.name}')
    assert not broken, '\n'.join(broken)


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('# Title\n\n[there](missing.md) [here](#title) [not](#nothing)\n')
    assert relative_links(page) == ['missing.md', '#title', '#nothing']
    assert anchors(page) == {'title'}
    assert slug("What the defaults change from the paper's method, and why") == \
        'what-the-defaults-change-from-the-papers-method-and-why'


def test_readme_is_a_front_page():
    assert len((REPO / 'README.md').read_bytes()) <= README_LIMIT
