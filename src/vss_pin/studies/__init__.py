"""studies subpackage of vss_pin."""
