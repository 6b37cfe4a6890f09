"""What the console scripts share and nothing else uses: their arguments (parameters, params files),
the Dask runner of the offline tools' --cluster, and the one way a command refuses (exits.py).
"""
