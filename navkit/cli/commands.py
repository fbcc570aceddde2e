"""The commands ``navkit`` offers, in pipeline order."""

from navkit.cli.inspect import inspect_command
from navkit.cli.learning import calibrate_command, label_command, train_command, tune_command, validate_command
from navkit.cli.navigation import compare_command, episodes_command, eval_command, plan_command, report_command
from navkit.cli.scene import scene
from navkit.cli.stages import frontiers_command, map_command, render_command, show_command

COMMANDS = [scene, episodes_command, render_command, map_command, frontiers_command, label_command, train_command,
            validate_command, calibrate_command, tune_command,
            plan_command, eval_command, report_command, compare_command, inspect_command, show_command]
