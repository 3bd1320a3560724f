"""The package's version, on the ground floor so that every module may name it (``iwr_calib.__version__``)."""

__version__ = "0.2.0"
