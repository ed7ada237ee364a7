"""The paper's measures, each computed in one place.

The report (`tl reproduce`), the dashboard's views, static/'s verification and the tests all
call these, so they agree by construction:

- `seeds`: mean ± standard error over seeds, of scalars and of learning curves.
- `last_moment`: P(jump in A) of a learned table, and the exact answer of each agent.
- `two_goal`: the exact table each agent of the Two-Goal Gridworld converges to.
- `queue_of_cars`: P(dangerous) over (remaining time, slot) of a table or a policy, the
  time-limited optimum, and the agreement between the two.

The exact returns of policies themselves come from dynamic programming, `tl_core.exact`.
"""
