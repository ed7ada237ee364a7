"""The public API of `tl_core` for students, notebooks and scripts (the lessons' notebooks,
`lessons/notebooks/`, use nothing else). Import it as `from tl_core import api`.

Environments (Gymnasium ids, registered on import): `LAST_MOMENT`, `TWO_GOAL`,
`QUEUE_OF_CARS`, `DIFFICULT_GRIDWORLD`, and the probes `CONSTANT_PROBE`, `LAST_STATE_PROBE`.
An agent is named "standard", "ta", "peb" or "ta+peb" (`Switches`: TA, section 2; PEB,
section 3); both switches off is the paper's standard agent.

Solve exactly (dynamic programming; tables Q[tau, s, a] are indexed by the remaining time):
    `time_limited_q` (equation 2, backward induction), `time_unlimited_q` (equation 1, value
    iteration), `time_unaware_q` (the standard agent's aliased fixed point, section 2.2),
    `exact_q(agent, ...)` (whichever the agent converges to), `solve` (what `tl solve`
    prints), `greedy_return`, `start_return`, `perceived_continuation`,
    `time_unaware_values` and `time_limited_values` (what value learners converge to), and
    per environment: `last_moment_return`, `last_moment_best_time_unaware`, `p_jump`,
    `exact_p_jump`; `cells_heading_for_the_far_goal`, `cell_name`, `goals`,
    `moves_between`; `queue_optimum_p_dangerous`, `queue_p_dangerous`, `queue_agreement`,
    `queue_return`, `queue_optimum_return`, `queue_best_time_unaware`.

Train tabular Q-learning (several seeds at once): `train(preset, agent, seeds, **overrides)`
    returns a `TabularRun` (tables per seed, returns, learning `curve`); `tabular_presets`,
    `tabular_config`, `train_config`.

The rules themselves (`tl_core.time_limits`): `bootstraps` and `td_target` (equations 4 and
    6), `gae_advantages`, `remaining_time_feature`, `remaining_steps`.

Shipped results (static/, no PPO training): `shipped_names`, `load_shipped` (a PPO agent),
    `evaluate_shipped`, `values_along_episode`, `shipped_curve`, `shipped_curve_set`;
    the campaign over the paper's seeds: `campaign_experiments`, `campaign_runs`,
    `campaign_curve`, `campaign_demo`; `tl probe`: `probe`, `probe_answers`, `probe_limits`,
    `shipped_probe_results`, `PROBE_GAMMA`.

The lessons' numbers (`tl_core.claims`): `claim`, `claim_text`, `claim_description`,
    `paper_value`, `claim_names`.

Plots (plotly figures): `plot_grid_values`, `plot_curves`, `plot_lines`, `plot_bars`,
    `plot_heatmaps`, `agent_color`, `agent_label`.

Nothing here imports torch until a checkpoint is loaded or a probe runs.
"""

from tl_core.api.exact_answers import (
    CONSTANT_PROBE,
    DIFFICULT_GRIDWORLD,
    LAST_MOMENT,
    LAST_STATE_PROBE,
    QUEUE_OF_CARS,
    TWO_GOAL,
    cell_name,
    cells_heading_for_the_far_goal,
    default_settings,
    exact_p_jump,
    exact_q,
    goals,
    greedy_return,
    last_moment_best_time_unaware,
    last_moment_return,
    model,
    moves_between,
    p_jump,
    perceived_continuation,
    queue_agreement,
    queue_best_time_unaware,
    queue_optimum_p_dangerous,
    queue_optimum_return,
    queue_p_dangerous,
    queue_return,
    solve,
    start_return,
    time_limited_q,
    time_limited_values,
    time_unaware_q,
    time_unaware_values,
    time_unlimited_q,
)
from tl_core.api.numbers import claim, claim_description, claim_names, claim_text, paper_value
from tl_core.api.plots import (
    agent_color,
    agent_label,
    plot_bars,
    plot_curves,
    plot_grid_values,
    plot_heatmaps,
    plot_lines,
)
from tl_core.api.results import (
    PROBE_GAMMA,
    ShippedAgent,
    campaign_curve,
    campaign_demo,
    campaign_experiments,
    campaign_runs,
    evaluate_shipped,
    load_shipped,
    probe,
    probe_answers,
    probe_limits,
    shipped_curve,
    shipped_curve_set,
    shipped_names,
    shipped_probe_results,
    values_along_episode,
)
from tl_core.api.training import (
    Curve,
    TabularRun,
    tabular_config,
    tabular_presets,
    train,
    train_config,
)
from tl_core.time_limits import (
    PEB,
    STANDARD,
    TIME_AWARE,
    Switches,
    bootstraps,
    gae_advantages,
    remaining_steps,
    remaining_time_feature,
    td_target,
)

__all__ = [
    "CONSTANT_PROBE",
    "DIFFICULT_GRIDWORLD",
    "LAST_MOMENT",
    "LAST_STATE_PROBE",
    "PEB",
    "PROBE_GAMMA",
    "QUEUE_OF_CARS",
    "STANDARD",
    "TIME_AWARE",
    "TWO_GOAL",
    "Curve",
    "ShippedAgent",
    "Switches",
    "TabularRun",
    "agent_color",
    "agent_label",
    "bootstraps",
    "campaign_curve",
    "campaign_demo",
    "campaign_experiments",
    "campaign_runs",
    "cell_name",
    "cells_heading_for_the_far_goal",
    "claim",
    "claim_description",
    "claim_names",
    "claim_text",
    "default_settings",
    "evaluate_shipped",
    "exact_p_jump",
    "exact_q",
    "gae_advantages",
    "goals",
    "greedy_return",
    "last_moment_best_time_unaware",
    "last_moment_return",
    "load_shipped",
    "model",
    "moves_between",
    "p_jump",
    "paper_value",
    "perceived_continuation",
    "plot_bars",
    "plot_curves",
    "plot_grid_values",
    "plot_heatmaps",
    "plot_lines",
    "probe",
    "probe_answers",
    "probe_limits",
    "queue_agreement",
    "queue_best_time_unaware",
    "queue_optimum_p_dangerous",
    "queue_optimum_return",
    "queue_p_dangerous",
    "queue_return",
    "remaining_steps",
    "remaining_time_feature",
    "shipped_curve",
    "shipped_curve_set",
    "shipped_names",
    "shipped_probe_results",
    "solve",
    "start_return",
    "tabular_config",
    "tabular_presets",
    "td_target",
    "time_limited_q",
    "time_limited_values",
    "time_unaware_q",
    "time_unaware_values",
    "time_unlimited_q",
    "train",
    "train_config",
    "values_along_episode",
]
