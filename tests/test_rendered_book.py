"""The built book in a real browser, offline: math typeset, tables parsed, figures loaded,
animations playing, links resolved (the PDF among them), no JavaScript error, nothing fetched
from outside, and no chapter showing its ledger's bookkeeping expanded.

Run by ``make test-book`` after ``make book``; it needs Chromium and its driver (Debian's
``chromium`` and ``chromium-driver``).  Without a built book the tests skip, unless
``THESIS_BOOK_REQUIRED=1`` (set by ``make test-book``), where a missing book or browser fails.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

BUILD = Path(__file__).resolve().parents[1] / "_build" / "html"
REQUIRED = os.environ.get("THESIS_BOOK_REQUIRED") == "1"
SKIPPED_PAGES = {"genindex.html", "search.html", "py-modindex.html", "index.html"}
THESIS_FIGURES = 45


def _pages() -> list[Path]:
    if not BUILD.is_dir():
        return []
    return sorted(p for p in BUILD.rglob("*.html")
                  if p.name not in SKIPPED_PAGES
                  and not any(part.startswith("_") for part in p.relative_to(BUILD).parts))


def _missing(what: str):
    if REQUIRED:
        pytest.fail(what)
    pytest.skip(what)


@pytest.fixture(scope="module")
def browser():
    if not _pages():
        _missing(f"no built book in {BUILD}: run make book first")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if chromium is None or driver_path is None:
        _missing("Chromium and chromedriver are needed (Debian: apt-get install chromium "
                 "chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync",
                 "--allow-file-access-from-files",
                 # no network: every host name fails to resolve and every proxy call is refused
                 "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=webdriver.ChromeService(executable_path=driver_path),
                              options=options)
    driver.set_script_timeout(60)
    driver.set_page_load_timeout(120)
    yield driver
    driver.quit()


# The page's text outside code: code cells may print backslashes and pipes of their own.
_PROSE = """
const copy = document.querySelector('main') ? document.querySelector('main').cloneNode(true)
                                            : document.body.cloneNode(true);
copy.querySelectorAll('pre, code, script, style, .highlight, mjx-container, .cell_input')
    .forEach(e => e.remove());
return copy.textContent;
"""

_WAIT_FOR_MATH = """
const done = arguments[arguments.length - 1];
if (!window.MathJax || !MathJax.startup || !MathJax.startup.promise) { done('no mathjax'); }
else { MathJax.startup.promise.then(() => done('typeset'), e => done('error: ' + e)); }
"""

# Each embedded animation: does its frame image load, and does "next frame" change it?
_ANIMATIONS = """
return Array.from(document.querySelectorAll('img[id^="_anim_img"]')).map(img => {
  const before = img.src;
  const next = Array.from(document.querySelectorAll('button'))
      .find(b => (b.getAttribute('onclick') || '').includes(img.id.slice(9) + '.next_frame'));
  if (next) { next.click(); }
  return [img.complete && img.naturalWidth > 0, Boolean(next) && img.src !== before];
});
"""

# Each code cell's source and whether the reader sees it without unfolding anything.
_CODE_INPUTS = """
return Array.from(document.querySelectorAll('.cell_input')).map(e => [
  e.textContent,
  e.checkVisibility ? e.checkVisibility() : e.getClientRects().length > 0]);
"""

_FIGURES = """
return Array.from(document.querySelectorAll('figure')).map(f => {
  const caption = f.querySelector('figcaption');
  const img = f.querySelector('img');
  return [caption ? caption.textContent.trim() : '',
          img ? img.complete && img.naturalWidth > 0 : false];
});
"""


@pytest.fixture(scope="module")
def rendered(browser):
    """Per page: what the browser saw."""
    seen = {}
    for page in _pages():
        browser.get(page.as_uri())
        state = browser.execute_async_script(_WAIT_FOR_MATH)
        seen[page] = {
            "math_state": state,
            "math": browser.execute_script(
                "return document.querySelectorAll('mjx-container').length"),
            "source_math": "math notranslate" in page.read_text(encoding="utf-8"),
            "prose": browser.execute_script(_PROSE),
            "figures": browser.execute_script(_FIGURES),
            "animations": browser.execute_script(_ANIMATIONS),
            "code_inputs": browser.execute_script(_CODE_INPUTS),
            "links": browser.execute_script(
                "return Array.from(document.querySelectorAll('a[href]')).map(a => a.href)"),
            "resources": browser.execute_script(
                "return performance.getEntriesByType('resource').map(e => e.name)"),
            "log": [entry for entry in browser.get_log("browser")
                    if entry.get("level") == "SEVERE"],
        }
    return seen


def test_every_page_typesets_its_math_offline(rendered):
    for page, seen in rendered.items():
        if not seen["source_math"]:
            continue
        assert seen["math_state"] == "typeset", f"{page.name}: MathJax {seen['math_state']}"
        assert seen["math"] > 0, f"{page.name}: no MathJax output"
        raw = re.findall(r"\\\(|\\\[|\$\$", seen["prose"])
        assert not raw, f"{page.name}: raw TeX delimiters left in the text: {raw[:3]}"


def test_every_displayed_table_is_an_html_table(rendered):
    for page, seen in rendered.items():
        rows = re.findall(r"\|\s*:?-{3,}:?\s*\|", seen["prose"])
        assert not rows, f"{page.name}: a Markdown table was not parsed: {rows[:2]}"


def test_every_thesis_figure_loads_with_its_caption(rendered):
    numbers = set()
    for page, seen in rendered.items():
        for caption, loaded in seen["figures"]:
            match = re.match(r"Fig(?:ure|\.)\s*[\d.]*\s*Thesis Figure (\d+\.\d+):", caption) \
                or re.match(r"Thesis Figure (\d+\.\d+):", caption)
            if match:
                assert loaded, f"{page.name}: the image of Thesis Figure {match[1]} did not load"
                numbers.add(match[1])
    assert len(numbers) == THESIS_FIGURES, sorted(numbers)


def test_the_animations_play(rendered):
    players = 0
    for page, seen in rendered.items():
        for loaded, advances in seen["animations"]:
            players += 1
            assert loaded and advances, f"{page.name}: an animation does not show or advance"
    assert players >= 4                      # parking, figure eight, formation, reorganisation


def test_no_chapter_shows_a_ledger_claim_expanded(rendered):
    folded, shown = 0, 0
    for page, seen in rendered.items():
        if not re.match(r"ch\d\d_", page.name):
            continue
        for source, visible in seen["code_inputs"]:
            if "ledger.claim(" in source:
                assert not visible, f"{page.name}: a ledger.claim block is expanded: {source[:120]!r}"
                folded += 1
            elif visible:
                shown += 1
    assert folded >= 50, f"only {folded} claim blocks found folded: were the chapters rendered?"
    assert shown >= 30, f"only {shown} code cells are shown: the computations must stay visible"


def test_the_landing_page_links_the_pdf(rendered):
    (landing,) = [seen for page, seen in rendered.items() if page.name == "intro.html"]
    pdfs = [href for href in landing["links"] if urlparse(href).path.endswith("/book.pdf")]
    assert pdfs, "the landing page has no link to the PDF"
    target = Path(unquote(urlparse(pdfs[0]).path))
    assert target.is_file() and target.read_bytes()[:5] == b"%PDF-", \
        f"{target} is not the PDF: run make pdf after make book"


def test_internal_links_resolve(rendered):
    for page, seen in rendered.items():
        for href in seen["links"]:
            url = urlparse(href)
            if url.scheme != "file":
                continue
            target = Path(unquote(url.path))
            assert target.exists(), f"{page.name}: broken link {href}"
            if url.fragment and target.suffix == ".html":
                html = target.read_text(encoding="utf-8")
                assert f'id="{unquote(url.fragment)}"' in html, \
                    f"{page.name}: link to a missing anchor {href}"


def test_no_page_logs_a_javascript_error(rendered):
    for page, seen in rendered.items():
        assert not seen["log"], f"{page.name}: {seen['log'][:2]}"


def test_nothing_is_fetched_from_outside(rendered):
    for page, seen in rendered.items():
        outside = [r for r in seen["resources"] if not r.startswith(("file:", "data:", "blob:"))]
        assert not outside, f"{page.name}: fetched {outside[:3]}"
    # and the HTML itself names no external script, style sheet, font or image
    pattern = re.compile(r"<(?:script|link|img|iframe)[^>]+(?:src|href)=\"(https?:)?//", re.I)
    for page in _pages():
        assert not pattern.search(page.read_text(encoding="utf-8")), page.name
