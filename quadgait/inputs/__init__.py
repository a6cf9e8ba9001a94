"""What a user hands in besides the body: parameter files and speed schedules. Imports model and body.
"""
