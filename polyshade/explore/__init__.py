"""`polyshade explore`: an interactive explorer of the illumination model in the browser.

The lecture's two interactive demos (an illumination-model applet and a Mach-band applet) rendered
live by polyshade: a small HTTP server on the standard library (server.py) computes each frame with
render_frame (engine.py), from parameters validated against one table (params.py); the page
(static/: plain HTML, CSS and JavaScript, nothing loaded from outside the machine) builds its
controls from that table and draws the Mach-band view and the Gouraud scanline plot on canvases.

    from polyshade.explore import Explorer, make_server
    server = make_server(Explorer(), port=0)      # the built-in icosphere, a free loopback port
    print(server.url); server.serve_forever()
"""
from .engine import Explorer, Superseded
from .params import PARAMS, ParamError, parse_query
from .server import ExplorerServer, is_loopback, make_server

__all__ = ["Explorer", "ExplorerServer", "PARAMS", "ParamError", "Superseded", "is_loopback",
           "make_server", "parse_query"]
