"""Accuracy reports behind ``mocapnet-total evaluate``: each suite in its own module."""
