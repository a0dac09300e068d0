"""prefpolicy: teach a treatment policy from an expert's preferences."""

__version__ = "0.1.0"
