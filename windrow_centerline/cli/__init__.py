"""The console scripts, one module each; each ``main`` parses its arguments and calls the layers below.
"""
