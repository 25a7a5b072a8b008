"""tiltti.kernels: Taichi compute only (arrays in, arrays out).

Nothing here imports the layers above (``tiltti`` core, ensembles, validation): numpy and taichi
only, no file I/O beyond handing Taichi the offline-cache folder it is given.
"""
