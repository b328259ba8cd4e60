"""Task environments and their registration."""
