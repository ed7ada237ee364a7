"""Browsers that play the same thing share one layer of the server-level scene.

A real `tl serve`: two protocol clients open the photo finish and a third another view. Once
both watchers play the same policies, the photo finish's poses reach both from the
server-level scene (owner ""), under one hidden root that each shows with a visible frame of
its own; the third client gets
the same server-level messages but no frame of its own, so its page draws none of it. Then
two real Chromium pages on the photo finish both animate (the shared hoppers are drawn in
each), and a page that leaves the view stops showing them.
"""

from __future__ import annotations

import re
import time

from tests.dashboard_support import canvas_image, changed_fraction, choose_view, open_dashboard
from tests.viser_client import ProtocolClient, run_coroutine

PHOTO_FINISH = "Hopper photo finish (Fig. 5)"
OTHER = "Learning curves (Figs. 3, 6, 7)"  # no 3D scene of its own
ROOT = re.compile(r"^/views/photo-finish/s(\d+)$")


async def classroom(url: str) -> tuple[list[ProtocolClient], list[int]]:
    """Two watchers and a bystander, until both watchers show one layer (a fresh server adds
    the shipped runs to its store first: until both play the same policies they are on
    different stages), then a few seconds more."""
    clients = [ProtocolClient(url) for _ in range(3)]
    for client in clients:
        await client.connect()
    await clients[0].set("View", PHOTO_FINISH)
    await clients[1].set("View", PHOTO_FINISH)
    await clients[2].set("View", OTHER)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        for client in clients:
            await client.receive(0.25)
        shown = [roots(watcher, shared=False) for watcher in clients[:2]]
        if shown[0] and shown[0] == shown[1]:
            break
    marks = [len(client.frames) for client in clients]  # from here: the layer as it plays
    for _ in range(16):
        for client in clients:
            await client.receive(0.25)
    for client in clients:
        await client.close()
    return clients, marks


def messages(client: ProtocolClient, since: int = 0) -> list[dict]:
    return [message for _, batch in client.frames[since:] for message in batch]


def roots(client: ProtocolClient, shared: bool) -> dict[str, bool]:
    """The stage roots in this client's stream that still stand, with their visibility:
    the server-level scene's (`shared`, owner "") or the client's own."""
    seen: dict[str, bool] = {}
    for message in messages(client):
        name = str(message.get("name", ""))
        if ROOT.match(name) and (message.get("owner") == "") == shared:
            if message["type"] == "SetSceneNodeVisibilityMessage":
                seen[name] = bool(message["visible"])
            elif message["type"] == "FrameMessage":
                seen.setdefault(name, True)
            elif message["type"] == "RemoveSceneNodeMessage":
                seen.pop(name, None)
    return seen


def test_watchers_get_one_shared_layer_and_show_it_with_a_frame_of_their_own(server):
    (first, second, other), marks = run_coroutine(classroom(server.url), timeout=300)
    for client in (first, second, other):
        assert client.errors == []
    shared = roots(first, shared=True)
    assert shared and not any(shared.values()), shared  # hidden in the server-level scene
    assert roots(second, shared=True) == shared
    (root,) = roots(first, shared=False)  # the one layer both watchers show
    for watcher, mark in zip((first, second), marks, strict=False):
        assert roots(watcher, shared=False) == {root: True}
        poses = [
            m
            for m in messages(watcher, mark)
            if m["type"] == "SceneNodeUpdateMessage" and str(m["name"]).startswith(root + "/live")
        ]
        assert len(poses) > 50 and {m.get("owner") for m in poses} == {""}
        own_poses = [
            m
            for m in messages(watcher, mark)
            if m["type"] == "SceneNodeUpdateMessage"
            and "/live/" in str(m["name"])
            and "batched_positions" in m.get("updates", {})
            and m.get("owner") != ""
        ]
        assert own_poses == []  # nothing posed per browser once they share the layer
    assert roots(other, shared=False) == {}  # its page draws none of it


def test_two_pages_on_the_view_both_draw_the_shared_hoppers(server, browser):
    pages = [open_dashboard(browser, server.url, 1280, 720) for _ in range(2)]
    try:
        for page in pages:
            choose_view(page, PHOTO_FINISH)
        pages[0].wait_for_timeout(4000)
        before = [canvas_image(page) for page in pages]
        pages[0].wait_for_timeout(700)
        after = [canvas_image(page, f"stage-layer-{i}") for i, page in enumerate(pages)]
        for was, now in zip(before, after, strict=True):
            assert changed_fraction(was, now) > 0.0003  # the hoppers move in both
        choose_view(pages[1], OTHER)
        pages[1].wait_for_timeout(1500)
        still = canvas_image(pages[1])
        pages[1].wait_for_timeout(700)
        assert changed_fraction(still, canvas_image(pages[1])) < 0.0003  # none left there
    finally:
        for page in pages:
            page.close()
