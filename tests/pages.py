"""A lab's page in headless chromium, for the browser tests (imported by name: tests/ is on the path)."""

import contextlib
import time

from leglab.app.bench.client import PageClient
from leglab.app.lab.viewer import Viewer, free_port

PAGE_LOAD_MS = 180_000
"""how long a page may take to draw its GUI [ms]: a fresh-clone CI run on a loaded 2-core machine saw
45-63 s, with two workers training beside their pages and chromium's software WebGL sharing the cores"""


@contextlib.contextmanager
def page_on(browser, lab):
    viewer = Viewer(lab, port=free_port())
    lab.start()
    viewer.start()
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    try:
        page.goto(viewer.url)
        page.wait_for_selector("canvas", timeout=PAGE_LOAD_MS)
        page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
        yield viewer, page
    finally:
        ctx.close()
        lab.shutdown()
        viewer.stop()


def pages_on_their_own_worlds(viewer, n: int) -> list[PageClient]:
    """`n` headless pages on `viewer` (a `Viewer` or a `StreamProcess`), page i on world i: each registered
    with the lab and receiving frames."""
    pages = [PageClient(viewer.url) for _ in range(n)]
    for i, page in enumerate(pages):
        page.wait_for("world")
        page.set_value("world", i)
    wait_until(lambda: viewer.num_clients == n, 30, f"{n} pages registered")
    counts = [p.frames for p in pages]
    wait_until(lambda: all(p.frames > c + 5 for p, c in zip(pages, counts, strict=True)), 30, "frames")
    return pages


def wait_until(cond, timeout: float, what: str) -> None:
    """Poll `cond` until it holds; fail with `what` after `timeout` seconds."""
    deadline = time.time() + timeout
    while not cond():
        assert time.time() < deadline, what
        time.sleep(0.02)
