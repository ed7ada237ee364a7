"""`tl probe`: which treatment of time limits does a learner implement?

On purpose-built environments (`tl_core.envs.probe_*`) the treatments of a truncation
converge to different values that are known exactly (`tl_core.probe.answers`, from
`tl_core.exact`). A probe trains a target on them (`tl_core.probe.targets`: our agents,
Stable-Baselines3's, or your own through `tl_core.probe.protocol`), reads its values along
real episodes (`tl_core.probe.reading`), and judges them by one rule
(`tl_core.probe.verdict`). `tl_core.probe.run.probe` does it all and returns a
`tl_core.probe.result.ProbeResult`.
"""
