"""Presenting results: matplotlib plots, meshcat 3-D views and the HTML report."""
