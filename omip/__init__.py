"""omip runtime."""
