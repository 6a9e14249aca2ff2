"""Development helpers shared by the demo and the tests (not part of the extension)."""
