"""Tracking methods under test, one module each, behind one Tracker interface.

Imports numpy, OpenCV and ``twin.interfaces`` only; a tracker never sees
ground truth.
"""
