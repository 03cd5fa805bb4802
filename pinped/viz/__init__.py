"""Views of a solution: matplotlib figures (:mod:`.figures`, :func:`.results.plot_results`) and
meshcat playback, live or as a standalone HTML file (:mod:`.playback`)."""
