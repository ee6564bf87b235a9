"""optimization subpackage."""
