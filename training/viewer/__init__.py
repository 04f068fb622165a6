"""`mrcap view`: a web viewer and planner workbench.

`session` holds the model (a layout, one or two policies stepped side by side, the page's
messages validated and answered), `params` the planner parameters the page edits, `server`
the transport (Starlette, WebSockets) and `static/` the page itself (plain HTML, JavaScript and
Canvas, no build step).
"""
