"""The documents hold together: every relative link and image of README.md, doc/*.md,
bench/README.md and test/README.md resolves to a file of the repository, an `#anchor` to a
heading of its target (GitHub's slugs), and the README stays a front page (under 200 lines)."""

import re

import pytest

from pkgtest import REPO

DOCUMENTS = sorted([REPO / 'README.md', REPO / 'bench' / 'README.md', REPO / 'test' / 'README.md',
                    *(REPO / 'doc').glob('*.md')])
README_LINES = 200

FENCE = re.compile(r'^(```|~~~).*?^\1[^\n]*$', re.M | re.S)
INLINE_CODE = re.compile(r'`[^`\n]*`')
LINK = re.compile(r'!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$', re.M)
SCHEME = re.compile(r'^[a-z][a-z0-9+.-]*:', re.I)


def prose(text):
    """The text without its code: fenced blocks and inline code spans."""
    return INLINE_CODE.sub('', FENCE.sub('', text))


def github_slug(heading):
    """The anchor GitHub gives a heading: lower case, punctuation dropped (letters, digits,
    '_', '-' and spaces kept), each space a '-'."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)   # a link: its text
    text = re.sub(r'<[^>]+>', '', text)                          # inline HTML
    return re.sub(r'[^\w\- ]', '', text.lower()).replace(' ', '-')


def anchors(path):
    """The anchors of a Markdown file's headings (a repeated slug gets -1, -2, ...)."""
    seen, out = {}, set()
    for _, heading in HEADING.findall(FENCE.sub('', path.read_text(encoding='utf-8'))):
        slug = github_slug(heading)
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        out.add(slug if count == 0 else f'{slug}-{count}')
    return out


def links(path):
    """The target of every link and image of a Markdown file, outside code."""
    return [m.group(1) for m in LINK.finditer(prose(path.read_text(encoding='utf-8')))]


def test_the_documents_exist():
    assert (REPO / 'README.md').is_file() and len(DOCUMENTS) >= 8, DOCUMENTS


def test_the_link_pattern_reads_markdown():
    """The checker itself: links and images found, code and URLs left alone, slugs as
    GitHub makes them."""
    text = ('[a](doc/x.md) ![b](doc/y.png "title") `[no](code.md)` [c](#anchor) '
            '[d](https://example.org/z) [e [f]](g.md#h)\n```\n[no](in_fence.md)\n```\n')
    assert [m.group(1) for m in LINK.finditer(prose(text))] == [
        'doc/x.md', 'doc/y.png', '#anchor', 'https://example.org/z', 'g.md#h']
    assert github_slug('Dynamics node: setpoints in, feedforward forces out') == \
        'dynamics-node-setpoints-in-feedforward-forces-out'
    assert github_slug('ros2_control: whole trajectories (JTC)') == \
        'ros2_control-whole-trajectories-jtc'
    assert github_slug('1. The excitation trajectory (`excitation`)') == \
        '1-the-excitation-trajectory-excitation'
    assert github_slug('Act 1, the paper\'s move P1 → P2') == 'act-1-the-papers-move-p1--p2'


@pytest.mark.parametrize('document', DOCUMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(document):
    broken = []
    for target in links(document):
        if SCHEME.match(target):
            continue                                   # a URL: not checked offline
        path, _, anchor = target.partition('#')
        resolved = (document.parent / path).resolve() if path else document
        if not resolved.exists():
            broken.append(f'{target}: no {resolved}')
        elif not resolved.is_relative_to(REPO):
            broken.append(f'{target}: outside the repository')
        elif anchor and resolved.suffix == '.md' and anchor not in anchors(resolved):
            broken.append(f'{target}: no heading #{anchor} in {resolved.relative_to(REPO)}')
    assert not broken, f'{document.relative_to(REPO)}: ' + '; '.join(broken)


def test_readme_is_a_front_page():
    lines = (REPO / 'README.md').read_text(encoding='utf-8').count('\n')
    assert lines < README_LINES, f'README.md has {lines} lines (a front page: < {README_LINES})'
