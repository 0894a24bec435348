"""The docs site in a real browser: `mkdocs build` output served on 127.0.0.1 to headless
Chromium (Debian's `chromium`, driven by Playwright): every page renders its title, its images
load, the navigation goes to another page and the search finds pages, with no request leaving
the local server."""

from __future__ import annotations

import functools
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from tests.helpers.chromium import browser  # noqa: F401 -- the fixture

from tests.test_docs import build_site

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.subprocess]



class Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The built site's folder and the local address serving it."""
    folder = tmp_path_factory.mktemp("docs") / "site"
    done = build_site(folder)
    assert done.returncode == 0, done.stderr
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=folder))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield folder, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()




def open_page(browser, url: str):
    """A page at url, with every request it made and every response that failed."""
    page = browser.new_context().new_page()
    requests, failed = [], []
    page.on("request", lambda r: requests.append(r.url))
    page.on("response", lambda r: r.status >= 400 and failed.append(f"{r.status} {r.url}"))
    page.on("requestfailed", lambda r: failed.append(f"failed {r.url}"))
    page.goto(url)
    page.wait_for_load_state("load")
    return page, requests, failed


def test_every_page_renders_with_its_images_loaded_and_nothing_from_the_network(browser, site):
    folder, base = site
    pages = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.html")
                   if p.name != "404.html")
    assert "index.html" in pages and "reference/keys.html" in pages and len(pages) >= 16
    for name in pages:
        page, requests, failed = open_page(browser, f"{base}/{name}")
        assert page.locator("article h1").first.inner_text().strip(), name
        for image in page.locator("article img").all():
            image.scroll_into_view_if_needed()
            page.wait_for_function("i => i.complete && i.naturalWidth > 0",
                                   arg=image.element_handle(), timeout=10_000)
        assert not failed, (name, failed)
        assert all(url.startswith(base) for url in requests), name
        page.context.close()


def test_the_gallery_shows_every_look(browser, site):
    _, base = site
    page, _, _ = open_page(browser, f"{base}/looks.html")
    widths = page.eval_on_selector_all("article img", "imgs => imgs.map(i => i.naturalWidth)")
    assert len(widths) >= 12 and all(w > 0 for w in widths)
    page.context.close()


def test_the_navigation_goes_to_the_method_page(browser, site):
    _, base = site
    page, _, _ = open_page(browser, f"{base}/index.html")
    page.locator("nav.md-nav--primary a", has_text="The method").first.click()
    page.wait_for_load_state("load")
    assert page.url.endswith("/method.html")
    assert page.locator("article h1").first.inner_text().startswith("The method")
    assert page.locator("h2#s13").count() == 1
    page.context.close()


def test_the_search_finds_the_budget_page_offline(browser, site):
    _, base = site
    page, requests, _ = open_page(browser, f"{base}/index.html")
    page.locator("input.md-search__input").click()
    page.locator("input.md-search__input").fill("displacement budget")
    results = page.locator(".md-search-result__item")
    results.first.wait_for(timeout=15_000)
    links = page.eval_on_selector_all(".md-search-result__item a",
                                      "links => links.map(a => a.href)")
    assert any("budget.html" in link for link in links)
    assert all(url.startswith(base) for url in requests)
    page.context.close()
