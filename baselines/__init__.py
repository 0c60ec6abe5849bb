"""shoal subpackage."""
