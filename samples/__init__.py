"""Embedded inputs (shipped in the package as mocapnet_total.samples); see README.md."""
