"""The explorer page (``quadgait explore``): one offline HTML page of a sweep, an atlas or a ramp.

:mod:`.page` (the command, the page, the server) over :mod:`.sim` (re-simulated sets) over :mod:`.data`
(maps, rows, filters) over :mod:`.commands` (the reproducing commands) over :mod:`.modules` (its
imports of the library, made on first use).
"""
