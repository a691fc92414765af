"""Toolpaths, G-code and serial streaming to a GRBL controller (issue 6; needs the ``rig`` extra)."""
