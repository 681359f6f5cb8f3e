"""Hardware drivers behind the `v2f.robot` protocols, and protocol emulators for tests and dry runs."""
