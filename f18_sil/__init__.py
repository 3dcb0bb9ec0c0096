"""f18-sil: software-in-the-loop toolkit for robust nonlinear trajectory control of an F/A-18 model."""

__version__ = "0.1.0"
