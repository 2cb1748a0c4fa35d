"""polamp: the command line on top of polamp_env, scenarios, agents and planners."""

__version__ = "0.1.0"
