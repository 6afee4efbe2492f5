"""Statistics shared by the stages: bounded least squares with intervals, cross-correlation lags.

A base-layer package: it imports nothing of hhvalid's stages, so ingest, align, validate, calibrate and
discover can all use it without an edge pointing back up the data flow.
"""
