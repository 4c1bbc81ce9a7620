"""Every relative link in the README and in docs/ (notes included) reaches a file, and every
``#anchor`` a heading of the page it points to (GitHub's heading anchors)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
LINK = re.compile(r"\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but ``-`` and ``_`` dropped,
    spaces to ``-``."""
    text = re.sub(r"<[^>]+>", "", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """The anchors of a page's headings (a repeated heading gets ``-1``, ``-2``, ...)."""
    out: set[str] = set()
    seen: dict[str, int] = {}
    for line in FENCE.sub("", page.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"#{1,6} (.*)", line)
        if m:
            s = slug(m.group(1))
            n = seen.get(s, 0)
            seen[s] = n + 1
            out.add(s if n == 0 else f"{s}-{n}")
    return out


def broken_links(pages: list[Path]) -> list[str]:
    broken = []
    for page in pages:
        for target in LINK.findall(FENCE.sub("", page.read_text(encoding="utf-8"))):
            if "://" in target or target.startswith("mailto:"):
                continue
            path, _, frag = target.partition("#")
            dest = page.parent / path if path else page
            name = page.relative_to(ROOT)
            if not dest.exists():
                broken.append(f"{name}: {target} (no such file)")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                broken.append(f"{name}: {target} (no such heading)")
    return broken


def test_slug_follows_github() -> None:
    assert slug("## 5. `paddysim replicate --out DIR [--trials N]`"[3:]) == (
        "5-paddysim-replicate---out-dir---trials-n"
    )
    assert slug("Speed-aided EKF (`detector.estimation.speed_ekf`, issue 18)") == (
        "speed-aided-ekf-detectorestimationspeed_ekf-issue-18"
    )


def test_the_check_finds_a_broken_file_and_a_broken_anchor(tmp_path: Path) -> None:
    page = tmp_path / "a.md"
    (tmp_path / "b.md").write_text("# Title\n\n## Part two\n")
    page.write_text("[ok](b.md#part-two) [gone](c.md) [bad](b.md#part-three) [self](#title)\n")
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        assert broken_links([page]) == [
            "a.md: c.md (no such file)",
            "a.md: b.md#part-three (no such heading)",
            "a.md: #title (no such heading)",
        ]
    finally:
        ROOT = saved


def test_every_relative_link_and_anchor_resolves() -> None:
    assert broken_links(PAGES) == []
