"""``panther design gearbox``: the actuator design tools of Section 2.2."""

from __future__ import annotations

import argparse

from panther_drake.cli.common import Parser, add_output_options, positive_float, report, table


def add_parser(subparsers) -> None:
    design = subparsers.add_parser("design", help="actuator design tools (Section 2.2)")
    design_sub = design.add_subparsers(dest="what", required=True, parser_class=Parser)
    gearbox = design_sub.add_parser("gearbox", help="gear ratio, inertia, gear-teeth IP (2.8)")
    gearbox.add_argument("--ratio", type=positive_float, default=23.36,
                         help="desired gear ratio (Section 2.2.2)")
    add_output_options(gearbox)
    gearbox.set_defaults(handler=run)


def summary(r: dict) -> list[str]:
    """The gear ratio, the teeth the integer program (2.8) chose and the inertias (2.12)."""
    ip, teeth = r["integer_program"], r["integer_program"]
    rows = [("desired ratio", r["ratio_desired"]),
            ("teeth (sun, planet 1, planet 2, ring)",
             f"{teeth['n_sun']}, {teeth['n_planet1']}, {teeth['n_planet2']}, {teeth['n_ring']}"),
            ("ratio of those teeth (2.6)", f"{ip['gear_ratio']:.6g}"),
            (f"integer program ({ip['solver']})", f"{ip['status']} in {ip['solve_time_s']:.3g} s"),
            ("same optimum as enumeration", r["same_optimum_error"])]
    rows += [(f"J_out {key} (2.12) vs Table 2.2", f"{v['J_out']:.4g} vs {v['J_out_table']:.4g}",
              "kg m^2") for key, v in r["inertia"].items()]
    return ["panther design gearbox", *table(rows)]


def run(args: argparse.Namespace) -> int:
    from panther_drake.robots.actuator import gearbox_report

    result = gearbox_report(args.ratio)
    report(args, result, summary(result))
    return 0
