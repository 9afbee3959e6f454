"""Temporary: cli.py still does ``from ballbot_drake.planning import core
as planning`` for plan_static_move.  Delete this file once cli.py imports
through ``ballbot_drake.planning`` (see the planning helper's report)."""

from ballbot_drake.planning.static import plan_static_move

__all__ = ["plan_static_move"]
