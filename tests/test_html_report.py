"""`blanketgen report OUT --html`, opened in a real browser (playwright driving Debian's
chromium): the first frame shows, the filters change what is shown, the arrows step."""

import json
import re
from pathlib import Path

import pytest

from conftest import chromium

pytestmark = pytest.mark.slow

SCREENSHOT = Path(__file__).resolve().parent.parent / "outputs" / "test-artifacts" / "html_report.png"


@pytest.fixture(scope="module")
def page_path(demo_out):
    page = demo_out / "augmented" / "report" / "index.html"
    assert page.exists()  # the demo writes it
    return page


def test_the_page_is_self_contained_and_links_only_existing_frames(page_path):
    html = page_path.read_text()
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", html)
    data = json.loads(re.search(r'id="blanketgen-data">(.*?)</script>', html, re.DOTALL).group(1))
    assert len(data["frames"]) == 3 and data["baseline"] is not None
    assert (page_path.parent / data["baseline"]["plot"]).exists()  # the baseline's plot, linked relatively
    for v in data["videos"]:
        frames = [f for f in data["frames"] if data["videos"][f[0]] is v]
        for f in frames:
            assert (page_path.parent / v[3] / f[2]).exists()
            assert (page_path.parent / v[4] / f"image_{f[1]:05d}.jpg").exists()


def test_the_browser_shows_the_first_frame_and_the_filter_changes_it(page_path, demo_out):
    from playwright.sync_api import sync_playwright

    coco = json.loads((demo_out / "augmented" / "json" / "coco_keypoints_test.json").read_text())
    cov = sorted(
        round(a["blanket_coverage"], 3) for a in coco["annotations"]
    )  # one person a frame; the page's rounding
    distinct = sorted(set(cov))
    threshold = (distinct[0] + distinct[1]) / 2 if len(distinct) > 1 else cov[0] + 0.0005
    first = min(coco["images"], key=lambda im: im["source_frame"])
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1200})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_path.as_uri())
            page.wait_for_function(
                "['aug', 'orig'].every(id => { const i = document.getElementById(id); "
                "return i && i.complete && i.naturalWidth > 0; })",
                timeout=15000,
            )
            assert f"frame {first['source_frame']}" in page.inner_text("#current")
            assert page.inner_text("#match-count") == "3 of 3 frames"
            assert page.locator("#labels circle").count() == sum(
                v > 0 for v in coco["annotations"][0]["keypoints"][2::3]
            )
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(SCREENSHOT), full_page=True)

            page.keyboard.press("ArrowRight")
            assert "frame 1" in page.inner_text("#current")
            # Coverage filter: above the least-covered frame's value, that frame drops out.
            page.fill("#cov-min", f"{threshold:.4f}")
            assert page.inner_text("#match-count") == f"{sum(c >= threshold for c in cov)} of 3 frames"
            page.fill("#cov-min", "0")
            page.select_option("#seq-filter", "test/knee_bend")
            assert page.inner_text("#match-count") == "3 of 3 frames"
            page.fill("#cov-min", "1")
            assert page.inner_text("#current") == "no frame matches the filter"
        finally:
            browser.close()
    assert errors == []
