"""Workflows over many sets: sweeps, ramps, searches and their objectives, the atlas, the headline
check and Ray. Imports analysis and below.
"""
