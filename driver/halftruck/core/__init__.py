"""What every layer shares: the error base class, the model's modes, the rules of settings
dataclasses (and the seed range), Ctrl-C/SIGTERM as a stop request. Imports nothing of the
layers above.
"""
