"""Browser view on Meshcat: robot runs, contact trails, true and estimated forces, rig scenes.

``View`` draws a run (``show_log``, ``show_estimate``, ``animate``) and writes it as a
self-contained page (``save_html``); ``save_run_html`` does all of it in one call for reports.
Live viewing goes through a Meshcat server bound to 127.0.0.1 (:func:`start_server`).
"""

from forceobs.viz.errors import PortInUse, ViewerError
from forceobs.viz.estimate import EstimateTrack, load_estimate
from forceobs.viz.server import ViewerServer, start_server
from forceobs.viz.view import View, save_run_html

__all__ = [
    "EstimateTrack",
    "PortInUse",
    "View",
    "ViewerError",
    "ViewerServer",
    "load_estimate",
    "save_run_html",
    "start_server",
]
