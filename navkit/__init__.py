"""navkit: learning-augmented model-based PointGoal navigation as composable stages over files."""

__version__ = "0.1.0"
