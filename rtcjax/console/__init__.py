"""The operator's browser console: a web server (Starlette + uvicorn) and its page.

`ConsoleOperator` is the real-person `Operator`: ``await ask(request)`` shows
the robot on every connected page and returns the action the operator clicks
(an object, then a target point; the goal object = reach now). ``update`` and
``report`` keep the page's robot list and outcomes current; ``label`` names a
robot (e.g. by its scene file). The websocket takes only the console's own page
(``Origin`` checked) and bounded messages; see `rtcjax.console.server`.
"""

from .operator import ConsoleOperator, is_loopback
from .server import create_app
from .state import PHASES, ConsoleState
from .view import scene_view

__all__ = ["ConsoleOperator", "ConsoleState", "PHASES", "create_app", "is_loopback", "scene_view"]
