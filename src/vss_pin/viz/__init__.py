"""viz subpackage of vss_pin."""
