"""index.html (SPEC §9) in a real browser: headless Chromium (Debian's `chromium`) driven by
Playwright, from file:// with the network off: every card, every image loaded, sorting."""

from __future__ import annotations


import pytest

from tests.helpers.chromium import browser  # noqa: F401 -- the fixture

from tests.helpers.batch_fixtures import LEVEL_COLOURS, batch_doc, levels_batch

pytestmark = pytest.mark.browser





def open_page(browser, batch_dir):
    context = browser.new_context(offline=True)
    page = context.new_page()
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto((batch_dir / "index.html").as_uri())
    page.wait_for_load_state("load")
    return page, requests


def card_ids(page) -> list[str]:
    return page.eval_on_selector_all("#cards .card", "cards => cards.map(c => c.id.slice(2))")


def test_every_variant_has_a_card_with_its_preview_loaded(browser, grid_batch):
    _, batch_dir = grid_batch
    doc = batch_doc(batch_dir)
    page, requests = open_page(browser, batch_dir)
    assert card_ids(page) == [r["id"] for r in doc["variants"]]
    for r in doc["variants"]:  # images load as their card is scrolled to (loading="lazy")
        image = page.locator(f"#v-{r['id']} img")
        image.scroll_into_view_if_needed()
        page.wait_for_function("i => i.complete && i.naturalWidth > 0", arg=image.element_handle(),
                               timeout=10_000)
    loaded = page.eval_on_selector_all(
        "#cards .card img", "imgs => imgs.map(i => i.complete && i.naturalWidth > 0)")
    assert loaded == [True] * 4
    assert all(url.startswith("file://") for url in requests)  # no server, no network
    for r in doc["variants"]:
        card = page.locator(f"#v-{r['id']}")
        text = card.inner_text()
        assert r["id"] in text and str(r["faces"]) in text and "built" in text
        for key in doc["keys"]:
            assert f"{r['values'][key]:g}" in text
        links = card.locator("a").evaluate_all("as => as.map(a => [a.textContent, a.href])")
        assert [label for label, _ in links] == ["GLB", "USD", "OBJ"]
        for _, href in links:
            assert (batch_dir / r["name"] / href.rsplit("/", 1)[1]).is_file()


def test_a_variant_growing_strands_shows_them_beside_its_shell(browser, strands_batch):
    doc = batch_doc(strands_batch)
    page, _ = open_page(browser, strands_batch)
    for r in doc["variants"]:
        card = page.locator(f"#v-{r['id']}")
        card.scroll_into_view_if_needed()
        images = card.locator("img")
        sources = images.evaluate_all("is => is.map(i => i.getAttribute('src'))")
        grows = r["values"]["strands.count"] > 0
        assert sources == [f"{r['name']}/preview.png"] + (
            [f"{r['name']}/preview_strands.png"] if grows else [])
        for k in range(len(sources)):
            page.wait_for_function("i => i.complete && i.naturalWidth > 0",
                                   arg=images.nth(k).element_handle(), timeout=10_000)
        # the card with strands is two columns wide, its two pictures side by side
        box = card.bounding_box()
        if grows:
            first, second = (images.nth(k).bounding_box() for k in range(2))
            assert second["x"] > first["x"] + first["width"] - 1 and first["y"] == second["y"]
            assert box["width"] > 1.9 * other_width(page, doc, r)


def test_a_variant_with_cards_shows_shell_cards_and_strands_side_by_side(browser, tmp_path):
    """SPEC §13: preview_cards.png between the shell's and the strands', a column each."""
    records = levels_batch(tmp_path)
    page, requests = open_page(browser, tmp_path)
    widths = []
    for r in records:
        card = page.locator(f"#v-{r['id']}")
        card.scroll_into_view_if_needed()
        images = card.locator("img")
        sources = images.evaluate_all("is => is.map(i => i.getAttribute('src'))")
        assert sources == [f"{r['name']}/{p}" for p in LEVEL_COLOURS if p in r["files"]]
        boxes = []
        for k in range(len(sources)):
            page.wait_for_function("i => i.complete && i.naturalWidth > 0",
                                   arg=images.nth(k).element_handle(), timeout=10_000)
            boxes.append(images.nth(k).bounding_box())
        for first, second in zip(boxes, boxes[1:]):  # left to right on one row, one size
            assert second["x"] > first["x"] + first["width"] - 1 and first["y"] == second["y"]
            assert abs(first["width"] - second["width"]) < 1
        widths.append(card.bounding_box()["width"])
    assert widths[1] > 1.9 * widths[0] and widths[2] > 2.8 * widths[0]
    assert all(url.startswith("file://") for url in requests)


def other_width(page, doc, record) -> float:
    other = next(r for r in doc["variants"] if r is not record)
    return page.locator(f"#v-{other['id']}").bounding_box()["width"]


def test_a_cards_copy_button_copies_the_command_that_writes_its_config(browser, grid_batch):
    """The card's command, `hairgen config <out>/fam/<folder> > my-look.yaml`, is copied to the
    clipboard; where the page has no clipboard, the button selects it for Ctrl-C."""
    _, batch_dir = grid_batch
    r = batch_doc(batch_dir)["variants"][1]
    line = f"hairgen config {batch_dir / r['name']} > my-look.yaml"
    for clipboard in (True, False):
        context = browser.new_context(offline=True)
        if clipboard:
            context.grant_permissions(["clipboard-read", "clipboard-write"])
        else:
            context.add_init_script("Object.defineProperty(navigator, 'clipboard', "
                                    "{value: undefined})")
        page = context.new_page()
        page.goto((batch_dir / "index.html").as_uri())
        card = page.locator(f"#v-{r['id']}")
        assert card.locator(".config code").inner_text() == line
        button = card.locator("button.copy")
        button.click()
        page.wait_for_function("b => b.textContent !== 'copy'", arg=button.element_handle(),
                               timeout=5_000)
        if clipboard:
            assert button.inner_text() == "copied"
            assert page.evaluate("navigator.clipboard.readText()") == line
        else:
            assert button.inner_text() == "selected"
            assert page.evaluate("String(window.getSelection())") == line
        context.close()


@pytest.mark.parametrize("width", [1400, 800])
def test_a_cards_keys_and_seed_read_on_one_line_each(browser, random_batch, width):
    """Each varied key's short label (its full path on hover), the seed and the numbers stay on
    one line, whole, in a wide and a narrow window: no key broken mid-word."""
    _, batch_dir = random_batch
    doc = batch_doc(batch_dir)
    context = browser.new_context(offline=True, viewport={"width": width, "height": 900})
    page = context.new_page()
    page.goto((batch_dir / "index.html").as_uri())
    cells = page.eval_on_selector_all("#v-%s td" % doc["variants"][0]["id"], """tds => tds.map(
        td => [td.className, td.textContent, td.title, td.getClientRects().length,
               td.getBoundingClientRect().height, parseFloat(getComputedStyle(td).lineHeight),
               td.scrollWidth <= td.clientWidth])""")
    keys = [(c[1], c[2]) for c in cells if c[0] == "key" and c[2]]
    assert keys == [("noise.amp", "displacement.noise.amp"),
                    ("locks[0].freq", "displacement.locks[0].freq"),
                    ("material.color", "material.color")]
    for cls, text, _, _, height, line, whole in cells:
        if cls in ("key", "seed") or text.replace(".", "").isdigit():
            assert height < 1.5 * line and whole, (cls, text, height, line)
    context.close()


def test_sorting_by_a_varied_value_reorders_the_cards(browser, grid_batch):
    _, batch_dir = grid_batch
    doc = batch_doc(batch_dir)
    page, _ = open_page(browser, batch_dir)
    ids = [r["id"] for r in doc["variants"]]
    freq = {r["id"]: r["values"]["displacement.waves[0].freq"] for r in doc["variants"]}
    # the page opens in batch order, and its sort control says so
    assert card_ids(page) == ids
    assert page.eval_on_selector("#sort-key", "s => s.options[s.selectedIndex].text") == \
        "batch order"
    page.select_option("#sort-key", label="displacement.waves[0].freq")
    expected = sorted(ids, key=lambda i: (freq[i], ids.index(i)))
    assert card_ids(page) == expected != ids
    page.click("#sort-order")  # descending
    assert card_ids(page) == sorted(ids, key=lambda i: (-freq[i], ids.index(i)))
    page.select_option("#sort-key", label="id")
    assert card_ids(page) == sorted(ids, reverse=True)
    page.select_option("#sort-key", label="batch order")
    assert card_ids(page) == ids[::-1]


def test_a_failed_variant_shows_its_error(browser, failing_batch):
    _, _, batch_dir = failing_batch
    doc = batch_doc(batch_dir)
    page, _ = open_page(browser, batch_dir)
    for r in doc["variants"]:
        card = page.locator(f"#v-{r['id']}")
        if r["status"] == "failed":
            assert "failed" in card.get_attribute("class")
            assert card.locator(".error").inner_text() == r["error"]
            assert card.locator("img").count() == 0
        else:
            assert card.locator(".error").count() == 0
            card.locator("img").scroll_into_view_if_needed()
            page.wait_for_function("i => i.complete && i.naturalWidth > 0",
                                   arg=card.locator("img").element_handle(), timeout=10_000)
