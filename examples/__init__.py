"""Examples of learners `tl probe` can check (`tl probe examples.cleanrl_ppo:make_buggy`)."""
