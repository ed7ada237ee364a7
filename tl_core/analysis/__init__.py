"""The paper's measures, each computed in one place.

The report (`tl reproduce`), the dashboard's views, static/'s verification and the tests all
call these, so they agree by construction:

- `seeds`: mean ± standard error over seeds, of scalars and of learning curves.
- `last_moment`: P(jump in A) of a learned table, and the exact answer of each agent.
- `two_goal`: the exact table each agent of the Two-Goal Gridworld converges to.
- `queue_of_cars`: P(dangerous) over (remaining time, slot) of a table or a policy, the
  time-limited optimum, and the agreement between the two.
- `photo_finish`: whether a Hopper episode, a seed and the TA agent against the standard one
  end in Fig. 5's photo finish, by a rule fixed in its constants.
- `survival`: how long a policy survives past its training limit, up to 10^6 steps, and its
  discounted return (Fig. 6).
- `verdicts`: "A is higher than B" from one number per seed of each (difference of means
  against twice its standard error).

The exact returns of policies themselves come from dynamic programming, `tl_core.exact`.
"""
