"""omip derivation."""
