"""Walker2d with partial-episode bootstrapping (the paper's Fig. 6): the PEB hopper's view on
Walker2d-v5, trained on 300-step episodes and played without a time limit."""

from __future__ import annotations

from app.views import view_title
from app.views.peb_hopper import PEBLocomotionView


class WalkerView(PEBLocomotionView):
    id = "walker"
    title = view_title("walker")
    preset = "walker-peb"
    campaign = ("fig6-walker", ("T300",))
    summary = (
        "Walker2d-v5 trained on 300-step episodes, played here without a time limit (up to "
        "10^6 steps). Until the campaign's ten seeds are committed it plays the shipped pair, "
        "seed 0 at 1M steps, which disagrees with the paper: the PEB walker is faster (the "
        "higher discounted return) but falls after a few hundred steps, the standard one "
        "after a couple of thousand. Lesson 8 gives the numbers."
    )
