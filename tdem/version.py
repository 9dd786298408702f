"""The version of tdem (the bottom of the layers: every layer may name it)."""
__version__ = "0.1.0"
