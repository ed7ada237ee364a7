"""The numbers the lessons state (`tl_core.claims`), each computed by the code: a lesson's
`{{claim:NAME}}` is `claim_text(NAME)`, and `claim(NAME)` is the number itself."""

from __future__ import annotations

from tl_core import claims


def claim_names() -> list[str]:
    """Every claim's name."""
    return list(claims.CLAIMS)


def claim(name: str) -> float:
    """The claim's number, computed now (and cached)."""
    if name not in claims.CLAIMS:
        raise KeyError(f"unknown claim {name!r}")
    return float(claims.CLAIMS[name].compute())


def claim_text(name: str) -> str:
    """The claim as the lessons print it ("50%", "0.25", "+1")."""
    return claims.value(name)


def claim_description(name: str) -> str:
    """What the claim is, and the paper's section it is from."""
    return claims.CLAIMS[name].description


def paper_value(name: str) -> float | None:
    """The paper's own number for the claim, where it states one."""
    return claims.CLAIMS[name].paper
