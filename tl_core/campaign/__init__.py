"""The paper's experiments at the paper's scale: seeds 0, 1000, ..., 9000 and its budgets.

`experiments` lists them in the order they are run (the cheapest evidence for the headline
demos first); `runner` trains what is missing through the run manager, a seed group per
configuration, and writes each finished variant's per-seed metrics, curves, policies and
provenance under `static/campaign/` at once, so that a killed process loses at most the
groups in progress and a finished variant is never trained again. `tl campaign run|status`.
"""
