"""mocapnet-total: body, hands and face capture into one MocapNET-compatible BVH."""

__version__ = "0.1.0"

__all__ = ["__version__"]
