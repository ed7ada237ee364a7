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
        "10^6 steps). PEB bootstraps at the timeouts and keeps walking; the standard agent "
        "treated each timeout as a fall, without seeing it come."
    )
