"""`tl static build|verify`: the shipped checkpoints and curves of `static/`."""

from __future__ import annotations

import argparse
import sys

from tl_core.cli.common import RunFailed, UsageError, add_executor_options, add_store_options


def add_static_parser(commands, parser_class) -> None:
    static = commands.add_parser("static", help="the shipped checkpoints: build or verify")
    actions = static.add_subparsers(dest="action", required=True, parser_class=parser_class)
    verify = actions.add_parser(
        "verify",
        help="reload each checkpoint and campaign policy, re-measure its shipped numbers",
    )
    verify.add_argument(
        "names", nargs="*", help="only these artifacts (campaign/EXPERIMENT/VARIANT: a variant)"
    )
    verify.add_argument("--quick", action="store_true", help="short episodes (what tests run)")
    verify.add_argument("--json", action="store_true")
    build = actions.add_parser("build", help="train (or reuse) and export the artifacts")
    build.add_argument("names", nargs="*", help="only these artifacts")
    build.add_argument("--json", action="store_true")
    add_store_options(build)
    add_executor_options(build)


def cmd_static(args: argparse.Namespace, emit) -> int:
    from tl_core import shipped
    from tl_core.campaign import verify as campaign
    from tl_core.campaign.results import CampaignResults

    known = {a.name for a in shipped.ARTIFACTS} | {c.name for c in shipped.CURVE_SETS}
    if args.action == "verify":
        known |= {f"campaign/{e}/{v}" for e, v in CampaignResults().variants}
    unknown = [name for name in args.names if name not in known]
    if unknown:
        raise UsageError(f"unknown artifact {unknown[0]!r}; known: {', '.join(sorted(known))}")
    if args.action == "verify":
        artifacts = [n for n in args.names if not n.startswith("campaign/")]
        variants = [n for n in args.names if n.startswith("campaign/")]
        try:
            results = (
                []
                if variants and not artifacts
                else shipped.verify(quick=args.quick, names=artifacts)
            )
        except shipped.StaticError as error:
            raise UsageError(str(error)) from None
        if variants or not artifacts:
            results += campaign.verify(quick=args.quick, names=variants)
        lines = [
            f"{'ok  ' if r['ok'] else 'FAIL'} {r['name']:<28} {r['metric']}: measured "
            + _number(r["measured"])
            + f", shipped {_number(r['expected'])} (tolerance {r['tolerance']:.0%})"
            + (f" [{r['error']}]" if r.get("error") else "")
            for r in results
        ]
        emit(results, "\n".join(lines) or "no checkpoints in static/")
        return 0 if results and all(r["ok"] for r in results) else 1
    from tl_core.cli.common import open_manager

    manager = open_manager(args, tasks=len(shipped.ARTIFACTS))
    try:
        manifest = shipped.build(
            manager, names=args.names, progress=lambda text: print(text, file=sys.stderr)
        )
    except shipped.StaticError as error:
        raise RunFailed(str(error)) from None
    finally:
        manager.close()
    total = sum(entry["bytes"] for entry in manifest["artifacts"])
    emit(manifest, f"static/: {len(manifest['artifacts'])} artifacts, {total / 1e6:.1f} MB")
    return 0


def _number(value) -> str:
    return "-" if value is None else f"{value:.4g}"
