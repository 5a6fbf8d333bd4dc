"""controllers subpackage of vss_pin."""
