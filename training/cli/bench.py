"""`mrcap bench`: the paper's tables and figures, measured here beside the paper's numbers.

| subcommand | world | methods | paper |
|---|---|---|---|
| ``table1`` | pure kinematic simulation, Exp 1 | FG, MPC-C G/GF, MPC-P G/GF; MPC-C G/GF with R = 0.5 m | Table I |
| ``fig4`` (``scalability``) | pure simulation, Exp 1 layout: robots 4-128, obstacle sets 0-7 | FG, MPC-C G, MPC-P G | Fig. 4 |
| ``table3`` | physics world, ``exp2``, closed loop | FG, MPC-C G, MPC-P G | Table III |
| ``hardware`` | physics world, ``hw-*``, closed loop | FG, MPC-C G, MPC-P G | Fig. 5 |

Cases are interleaved and repeated (`training.experiments.paper.core`); a time is a median over repeats and
a ratio to the factor graph the median of per-repeat ratios. Everything except wall-clock times
is a deterministic function of the arguments. Each subcommand prints its table and writes
``NAME.json``, ``NAME.csv`` and ``NAME.png`` atomically under ``--out``.
"""  # noqa: E501

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError
from training.cli import options
from training.common.atomic import atomic_write
from training.common.jsonio import read_json
from training.experiments.paper.closed_loop import (
    TABLE3_POLICIES,
    draw_hardware,
    draw_table3,
    format_hardware,
    format_table3,
    hardware,
    table3,
)
from training.experiments.paper.core import with_method_keys
from training.experiments.paper.kinematic import (
    FIG4_METHODS,
    TABLE1_METHODS,
    draw_fig4,
    draw_table1,
    fig4,
    format_fig4,
    format_table1,
    table1,
)
from training.experiments.paper.published import OBSTACLE_SETS


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `bench` and its subcommands to the `mrcap` parser."""
    bench = sub.add_parser("bench", help="reproduce the paper's tables and figures")
    commands = bench.add_subparsers(dest="bench_command", required=True)

    def common(parser: argparse.ArgumentParser, repeats: int, methods: Sequence[str]) -> None:
        parser.add_argument(
            "--repeats",
            type=int,
            default=repeats,
            help=f"recorded repeats per case [{repeats}]",
        )
        parser.add_argument(
            "--warmup",
            type=options.nonnegative_int,
            default=1,
            help="unrecorded runs per case first [1]",
        )
        parser.add_argument(
            "--seed", type=options.seed_value, default=0, help="seed of the run order [0]"
        )
        parser.add_argument(
            "--methods",
            default=",".join(methods),
            help=f"comma-separated subset of {','.join(methods)}",
        )
        parser.add_argument(
            "--out", type=options.output_dir, default="results/bench", help="output folder"
        )
        options.add_quiet(parser)

    t1 = commands.add_parser("table1", help="Table I: Exp 1, pure simulation, every MPC variant")
    common(t1, 5, TABLE1_METHODS)
    t1.add_argument(
        "--robots", type=options.positive_int, default=4, help="robots in the formation [4]"
    )
    t1.set_defaults(func=table1)

    f4 = commands.add_parser(
        "fig4", aliases=["scalability"], help="Fig. 4: time against robots and obstacle sets"
    )
    common(f4, 5, FIG4_METHODS)
    f4.add_argument("--robots", default="4,8,16,32,64,128", help="robot counts (5 obstacles)")
    f4.add_argument(
        "--obstacles", default="0,1,2,5,7", help=f"obstacle sets, of {sorted(OBSTACLE_SETS)}"
    )
    f4.add_argument(
        "--base-robots",
        type=options.positive_int,
        default=4,
        help="robots in the obstacle sweep [4]",
    )
    f4.set_defaults(func=fig4)

    t3 = commands.add_parser("table3", help="Table III: exp2 on the physics world, closed loop")
    hw = commands.add_parser("hardware", help="Fig. 5: the hardware trials on the physics world")
    for parser, func in ((t3, table3), (hw, hardware)):
        common(parser, 5, tuple(TABLE3_POLICIES))
        options.add_mode(parser, help="robot controller [paper]")
        options.add_reference(
            parser, default="straight", help="reference path [straight: the paper's]"
        )
        parser.add_argument(
            "--goal-tolerance",
            type=options.positive_float,
            default=None,
            help="end episodes within this distance of the goal [m; preset's]",
        )
        parser.add_argument(
            "--noise",
            default="none",
            help="sensor and actuator noise: a preset of NOISE_PRESETS (vicon, gazebo) [none]",
        )
        parser.set_defaults(func=func)
    t3.add_argument("--scenario", default="exp2", help="preset [exp2]")

    rp = commands.add_parser("report", help="tables (Markdown) and figures from the JSON files")
    rp.add_argument("--out", default="results/bench", help="folder of the JSON files")
    rp.add_argument("--markdown", type=options.output_file, help="also write the Markdown here")
    rp.set_defaults(func=report)


REPORTS = {
    "table1": (format_table1, draw_table1),
    "fig4": (format_fig4, draw_fig4),
    "table3": (format_table3, draw_table3),
    "hardware": (format_hardware, draw_hardware),
}
"""Result name -> (text table, figure) of every subcommand, as `report` re-renders them."""


def report(args: argparse.Namespace) -> str:
    """Print the tables of every NAME.json under --out as Markdown; redraw NAME.png."""
    folder = Path(args.out)
    sections = []
    for name, (format_table, draw) in REPORTS.items():
        path = folder / f"{name}.json"
        if not path.exists():
            continue
        result: dict[str, Any] = with_method_keys(read_json(path, "bench result"))
        draw(folder, result)
        sections.append(f"```text\n{format_table(result)}\n```\n\n![{name}]({name}.png)")
    if not sections:
        raise UsageError(f"no bench results (table1.json, ...) in {folder}")
    text = "\n\n".join(sections) + "\n"
    print(text, end="")
    if args.markdown:
        with atomic_write(args.markdown, "w") as f:
            f.write(text)
    return text
