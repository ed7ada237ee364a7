"""The paper's measures, each computed in one place.

The report (`tl reproduce`), the dashboard's views, static/'s verification and the tests all
call these, so they agree by construction:

- `seeds`: mean ± standard error over seeds, of scalars and of learning curves.
- `last_moment`: P(jump in A) of a learned table, and the exact answer of each agent.
- `two_goal`: the exact table each agent of the Two-Goal Gridworld converges to, the cells
  whose values leak from out of reach, and those whose greedy walk heads for the far goal.
- `queue_of_cars`: P(dangerous) over (remaining time, slot) of a table or a policy, the
  time-limited optimum, the agreement between the two, the exact return of any policy and
  the best a time-unaware one can do.
- `photo_finish`: whether a Hopper episode, a seed and the TA agent against the standard one
  end in Fig. 5's photo finish, by a rule fixed in its constants.
- `survival`: how long a policy survives past its training limit, up to 10^6 steps, and its
  discounted return (Fig. 6).
- `dive_timing`: what diving at T rather than where a TA hopper falls would add to its
  return, discounted and not (Fig. 5).
- `verdicts`: "A is higher than B", "above a bound" and "within a tolerance" from one
  number per seed (against twice the standard error): holds, fails or inconclusive.

The exact returns of policies themselves come from dynamic programming, `tl_core.exact`.
"""
