"""Face capture: region tables (``regions``) and their eNSRM descriptors (``descriptor``)."""
