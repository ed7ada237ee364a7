import os
import tempfile

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# Every test (and every `tl` it starts) keeps its runs in a store of its own, never the user's.
os.environ["TL_DATA_DIR"] = tempfile.mkdtemp(prefix="tl-test-data-")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A real `tl serve` with a store of its own, for the tests of one module."""
    from tests.dashboard_support import ServeProcess

    serve = ServeProcess(tmp_path_factory.mktemp("serve") / "runs.sqlite")
    yield serve
    serve.stop()


@pytest.fixture(scope="session")
def browser():
    """Debian's headless Chromium, driven by Playwright."""
    from playwright.sync_api import sync_playwright

    from tests.dashboard_support import launch_chromium

    with sync_playwright() as playwright:
        chromium = launch_chromium(playwright)
        yield chromium
        chromium.close()


@pytest.fixture(scope="module")
def one_torch_thread():
    """One torch thread, as every training worker runs (`tl_core.train_ppo`). Over several
    threads PyTorch splits a batched product by its size, so a seed's rounding would depend
    on the size of its group."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
