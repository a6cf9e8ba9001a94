"""Pictures: gait diagrams, heatmaps and profiles, ramp ribbons, the atlas coverage, videos. Imports workflows
and below.
"""
