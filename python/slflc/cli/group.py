"""The ``slflc`` group: every command, each from the module of its layer."""

from __future__ import annotations

import sys

import click

from slflc.cli.bench import bench
from slflc.cli.errors import OneLineErrors
from slflc.cli.experiments import calibrate, campaign, tune
from slflc.cli.paper import baselines, reproduce
from slflc.cli.ros2 import ros2
from slflc.cli.simulation import analyze, simulate
from slflc.cli.vehicle import fly, identify, replay, report, sitl


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="slflc")
def main() -> None:
    """SL-FLC: simple-learning feedback-linearisation control for aerial robots."""


for command in (reproduce, baselines, simulate, analyze, fly, sitl, report, identify, replay,
                campaign, tune, calibrate, bench, ros2):
    main.add_command(command)

if __name__ == "__main__":
    sys.exit(main())
