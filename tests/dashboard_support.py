"""A real `tl serve` and a real headless Chromium (Debian's), for the dashboard tests."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "test-artifacts" / "screenshots"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServeProcess:
    """`tl serve` in a subprocess, on a free port, with its own store."""

    def __init__(
        self,
        store: Path,
        workers: int = 2,
        extra: tuple[str, ...] = (),
        prefix: tuple[str, ...] = (),
    ) -> None:
        """`prefix` goes before the command (a wrapper that execs it, such as `unshare`)."""
        self.port = free_port()
        command = [
            *prefix,
            sys.executable,
            "-m",
            "app.cli",
            "serve",
            "--port",
            str(self.port),
            "--store",
            str(store),
            "--workers",
            str(workers),
            *extra,
        ]
        self.started = time.monotonic()
        self.process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=ROOT,
            env={**os.environ},
        )
        self.output: list[str] = []
        self.url = self._wait_for_line(r"open (http://[\w.:]+)", timeout=30)
        self.ready_seconds = time.monotonic() - self.started
        self.teacher_link = None
        if "--classroom" in extra:
            self.teacher_link = self._wait_for_line(r"Teacher.*: (http://\S+)", timeout=10)

    def _wait_for_line(self, pattern: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            if not line:
                if self.process.poll() is not None:
                    raise RuntimeError("tl serve exited:\n" + "".join(self.output))
                continue
            self.output.append(line)
            match = re.search(pattern, line)
            if match:
                return match.group(1)
        raise RuntimeError(f"tl serve printed no {pattern!r}:\n" + "".join(self.output))

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def launch_chromium(playwright):
    executable = shutil.which("chromium")
    if executable is None:
        raise RuntimeError("Debian's chromium is needed: apt-get install -y chromium")
    return playwright.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)


# Here WebGL runs on the CPU (SwiftShader): while a page's 3D scene changes, Chromium's GPU
# process takes 1-2 cores, and every click waits for its slow frames (Playwright checks that an
# element stays still across two). viser renders nothing while its canvas is out of view, so a
# test that reads only the panel may open the page with the scene moved out of the window
# (`scene=False`): the panel, the scene's messages and the server are the same, and the walk
# through every lesson takes 46-58 s instead of 170-300. Moved, not `display: none`: a canvas of
# no size stalls a second page of the same browser for tens of seconds. Should viser's markup
# change so that the rule matches nothing, these tests still pass, only slower.
_HIDDEN_SCENE = "tl-test-hidden-scene"
_HIDE_SCENE = f"""document.addEventListener("DOMContentLoaded", () => {{
  const style = document.createElement("style");
  style.id = "{_HIDDEN_SCENE}";
  style.textContent =
    "div:has(> div > div > canvas[data-engine]) {{ transform: translateY(-300vh) !important; }}";
  document.head.appendChild(style);
}});"""


def new_page(browser, width: int = 1400, height: int = 850, scene: bool = True):
    """A page at `width` x `height`; `scene=False` moves the 3D view out (`_HIDE_SCENE`)."""
    page = browser.new_page(viewport={"width": width, "height": height})
    if not scene:
        page.add_init_script(_HIDE_SCENE)
    return page


def scene_hidden(page) -> bool:
    return bool(page.evaluate(f"() => !!document.getElementById({_HIDDEN_SCENE!r})"))


def open_dashboard(browser, url: str, width: int = 1400, height: int = 850, scene: bool = True):
    """The dashboard, its View dropdown shown; `scene=False` for a test that reads the panel
    alone (`_HIDE_SCENE`)."""
    page = new_page(browser, width, height, scene)
    page.goto(url)
    page.get_by_role("combobox", name="View").wait_for(timeout=30_000)
    return page


def choose_option(page, label: str, option: str) -> None:
    """Pick `option` in the dropdown labelled `label` (viser's dropdowns are comboboxes)."""
    page.get_by_role("combobox", name=label).click()
    page.get_by_role("option", name=option, exact=True).click()
    page.wait_for_timeout(300)


def choose_view(page, title: str) -> None:
    page.get_by_role("combobox", name="View").click()
    page.get_by_role("option", name=title, exact=True).click()
    page.wait_for_timeout(500)


def canvas_image(page, name: str | None = None) -> np.ndarray:
    """The 3D canvas as an RGB array (and saved as a test artifact if named)."""
    from io import BytesIO

    from PIL import Image

    if scene_hidden(page):
        raise RuntimeError("the scene is moved out of the window: open the page with scene=True")
    canvas = page.locator("canvas").first
    png = canvas.screenshot()
    if name is not None:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        (ARTIFACTS / f"{name}.png").write_bytes(png)
    return np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16)


def save_page(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def wait_until_status(page, text: str, timeout: float = 60.0) -> None:
    """Wait for `text` in the page (the views' status lines say "done", "running", ...)."""
    page.get_by_text(text).first.wait_for(timeout=timeout * 1000)


def changed_fraction(before: np.ndarray, after: np.ndarray) -> float:
    """Share of pixels that changed visibly between two images of one size."""
    return float((np.abs(before - after).sum(-1) > 30).mean())
