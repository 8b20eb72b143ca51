"""Where simulations run: the executor protocol, serial and process-pool executors, Dask, and
the choice a command's flags make.
"""
