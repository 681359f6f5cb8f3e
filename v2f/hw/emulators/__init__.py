"""Device emulators speaking the real protocols, for tests and dry runs without hardware."""
