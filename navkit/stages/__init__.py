"""The stages: each reads artifacts, calls the library and writes artifacts (one module per command)."""
