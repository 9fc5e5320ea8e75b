"""Interactive panels for the lessons: controls that re-plan or re-run, and figures drawn in the
browser (ipywidgets and bqplot, imported here and nowhere else in morolab). One module per
panel; :mod:`~morolab.widgets.panels` holds what they share.

Each panel holds its controls, a status line, one or two bqplot figures whose marks it updates,
and the latest result, so a lesson cell shows it and a test cell can move a control and check
the result::

    panel = TravelTimeExplorer([0, 0, 0], [53, 18, 30])
    panel                      # shows the controls and the figure
    panel.t1.value = 0.4       # re-plans at once; panel.schedule is the new plan

- :class:`TravelTimeExplorer` (lesson 4): travel time, rest speed and slots under the floor;
- :class:`ViaPointExplorer` (lesson 6): one joint through two via points;
- :class:`LineExplorer` (lesson 7): a line's resolution, synchronised against stepping;
- :class:`ControlPanel` (lesson 9): the closed loop switched on and off, on a given backend.
"""

from .control_panel import PANEL_MOVES, ControlPanel
from .line_explorer import LineExplorer
from .panels import snap
from .travel_time import TravelTimeExplorer
from .via_explorer import ViaPointExplorer

__all__ = ["TravelTimeExplorer", "ViaPointExplorer", "LineExplorer", "ControlPanel", "PANEL_MOVES", "snap"]
