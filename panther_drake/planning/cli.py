"""``panther plan ...``: the planners' subcommands.

Each planner package adds its own sub-subcommand through ``add_parser(plan_subparsers)``
(same protocol as :data:`panther_drake.cli.PLUGIN_MODULES`).
"""

import importlib
import importlib.util

#: Planner modules with ``add_parser(subparsers)``; absent ones are skipped.
PLANNER_CLI_MODULES: tuple[str, ...] = (
    "panther_drake.planning.micp.cli",
    "panther_drake.planning.hybrid.cli",
)


def _available(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def add_parser(subparsers) -> None:
    plan = subparsers.add_parser("plan", help="jumping planners for R1 and R2 (Chapters 4-5)")
    plan_sub = plan.add_subparsers(dest="planner", required=True,
                                   parser_class=type(plan))
    for name in PLANNER_CLI_MODULES:
        if _available(name):
            importlib.import_module(name).add_parser(plan_sub)
