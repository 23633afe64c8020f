"""System identification: fit a vehicle file's parameters to a logged dive through auvjax's own dynamics.

`log` reads and writes the dive CSV, `parameters` frees groups of a vehicle file's numbers under a
physical parametrisation, `fit` minimises the windowed prediction error (optimistix's
Levenberg-Marquardt), `synthetic` makes a dive of a known vehicle, `report` writes the fitted vehicle
file, the report and the figure (docs/identification.md).
"""
