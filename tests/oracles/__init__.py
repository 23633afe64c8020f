"""Independent re-implementations the tests check the package against (tests/ is on the tests' path)."""
